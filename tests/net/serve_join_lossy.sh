#!/usr/bin/env bash
# Real `posesynth serve` and `posesynth join` processes on loopback, a client behind the lossy UDP
# relay (posesynth_net_relay) where the case needs one. One case per run (each is its own CTest,
# label net_lossy):
#   join LOSS JITTER_MS [BURSTS]  a join (with the simulated headset's clip: 0.75 MB deflated)
#                                 completes within 3 s; a second join finds the scene in its cache
#                                 and receives a few kB
#   outage                        a client rejoins after a 3 s outage of its link
#   restart                       two clients reconnect by themselves after the server is killed
#                                 and started again
#   lockstep                      a lockstep client is killed: the session carries on without it,
#                                 and a new client for that user resumes at the current tick
#   flood                         forged connection packets and idle connections at the server: a
#                                 join takes at most 1 s longer than on the quiet server just before
#   cache                         a join killed and restarted is recognised (its token) and uses
#                                 its cached scene; the cache keeps to its bound; no temp folders
#   rejoin                        joins in a row through one loss-free relay (every client at the
#                                 relay's one upstream port): each needs one connection attempt
#   damaged                       a cached scene file damaged between two joins: the second join
#                                 fetches it again and succeeds, the file replaced, a line names it
# Usage: serve_join_lossy.sh POSESYNTH RELAY FLOOD SOURCE_DIR WORK_DIR PORT CASE [ARGS...]
set -uo pipefail
P=$1; RELAY=$2; FLOOD=$3; SRC=$4; WORK=$5; PORT=$6; CASE=$7; shift 7
EXP="$SRC/config/experiments/network/coembodiment_live.toml"
RPORT=$((PORT + 1))
rm -rf "$WORK"; mkdir -p "$WORK"; cd "$WORK" || exit 1
export POSESYNTH_CACHE_DIR="$WORK/cache"
fail() { echo "FAIL: $*"; for f in *.log; do echo "--- $f"; tail -n 25 "$f"; done; exit 1; }
trap 'kill $(jobs -p) 2>/dev/null' EXIT
"$P" serve --new-key session.key >/dev/null || fail "--new-key"
serve() {  # $1 log, rest: options
  local log=$1; shift
  "$P" serve "$EXP" --key-file session.key --port "$PORT" "$@" >"$log" 2>&1 &
}
serving() {  # waits until the server in log $1 listens (building its scenes takes a while)
  for _ in $(seq 200); do grep -q "^serving " "$1" && return 0; sleep 0.05; done
  fail "the server did not start"
}
field() {  # $1 summary, $2 key of its network section
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['network'][sys.argv[2]])" "$1" "$2"
}

case "$CASE" in
join)
  loss=$1; jitter=$2; bursts=()
  [[ ${3:-} == bursts ]] && bursts=(--bursts 0.04 5 10)
  serve serve.log --seconds 60
  timeout 70 "$RELAY" "$RPORT" "$PORT" "$loss" "$jitter" 55 7 "${bursts[@]}" >relay.log 2>&1 &
  serving serve.log  # the join's time is the link's, not the server's start-up
  timeout 60 "$P" join "127.0.0.1:$RPORT" --key-file session.key --as A --headless --frames 20 \
      --connect-timeout 40 --summary first.json >first.log 2>&1 || fail "the join over the lossy link failed"
  first_ms=$(field first.json join_ms); first_bytes=$(field first.json scene_bytes)
  timeout 60 "$P" join "127.0.0.1:$RPORT" --key-file session.key --as A --headless --frames 20 \
      --connect-timeout 40 --summary again.json >again.log 2>&1 || fail "the second join failed"
  again_ms=$(field again.json join_ms); again_bytes=$(field again.json scene_bytes)
  grep -q "not sent again" again.log || fail "the second join did not use its cached scene"
  (( again_bytes < 16384 )) || fail "a rejoin with the cached scene received $again_bytes scene bytes"
  (( first_bytes > 200000 )) || fail "the first join received only $first_bytes scene bytes (the clip, deflated)"
  # The issue's bound for a join of the default live experiment, its clip along (the client's own
  # figure: its connection, handshake and scene, not the process's start-up).
  python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) < 3000 else 1)" "$first_ms" \
      || fail "the first join took $first_ms ms (more than 3 s)"
  echo "loss $loss, jitter 0-$jitter ms ${bursts[*]}: join $first_ms ms ($first_bytes scene bytes); again $again_ms ms ($again_bytes)"
  ;;
outage)
  serve serve.log --seconds 30
  timeout 40 "$RELAY" "$RPORT" "$PORT" 0 0 25 1 --outage 3 3 >relay.log 2>&1 &
  sleep 0.5
  timeout 40 "$P" join "127.0.0.1:$RPORT" --key-file session.key --as A --headless --realtime --seconds 10 \
      --summary a.json >a.log 2>&1 || fail "the client did not carry on through the outage"
  grep -q "outage ends" relay.log || fail "the relay's outage did not happen"
  grep -q "rejoined as user A" a.log || fail "the client did not rejoin after the outage"
  (( $(grep -c "user A joined\|user A rejoined" serve.log) >= 2 )) || fail "the server did not see A come back"
  echo "outage: the client rejoined ($(field a.json reconnects) reconnect(s))"
  ;;
restart)
  serve serve1.log --seconds 30
  server=$!
  sleep 0.5
  timeout 40 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --realtime --seconds 9 \
      >a.log 2>&1 &
  a=$!
  timeout 40 "$P" join "127.0.0.1:$PORT" --key-file session.key --as B --headless --realtime --seconds 9 \
      >b.log 2>&1 &
  b=$!
  sleep 3
  kill -9 $server; wait $server 2>/dev/null
  sleep 0.5
  serve serve2.log --seconds 20
  wait $a || fail "client A did not carry on after the restart"
  wait $b || fail "client B did not carry on after the restart"
  grep -q "rejoined as user A" a.log || fail "client A did not rejoin the restarted server"
  grep -q "rejoined as user B" b.log || fail "client B did not rejoin the restarted server"
  grep -q "user A joined" serve2.log && grep -q "user B joined" serve2.log || fail "the new server lacks a client"
  echo "restart: both clients rejoined the restarted server"
  ;;
lockstep)
  serve serve.log --lockstep --frames 300
  server=$!
  sleep 0.5
  # A runs until the server ends the session: a frame whose tick is late shows the last Poses
  # and waits for that tick again, so a client's frames can outnumber the session's ticks.
  timeout 60 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --realtime --frames 100000 \
      >a.log 2>&1 &
  a=$!
  "$P" join "127.0.0.1:$PORT" --key-file session.key --as B --headless --realtime --frames 300 >b1.log 2>&1 &
  b=$!  # the client itself (not a timeout wrapper): it is killed below
  sleep 2.5
  kill -9 $b; wait $b 2>/dev/null
  sleep 3  # past the server's 2 s timeout: B is dropped, the session carries on with A
  timeout 60 "$P" join "127.0.0.1:$PORT" --key-file session.key --as B --headless --realtime --frames 100 \
      >b2.log 2>&1 &
  b2=$!
  timeout 60 tail --pid=$server -f /dev/null
  kill -0 $server 2>/dev/null && { kill $server; fail "the lockstep server did not reach its 300 ticks in 60 s"; }
  wait $server || fail "the lockstep server did not end cleanly"
  wait $a || fail "client A did not see the session to its end"
  wait $b2
  grep -q "user B.*\(timed out\|disconnected\)" serve.log || fail "the server did not drop the killed client"
  (( $(grep -c "user B joined\|user B rejoined" serve.log) >= 2 )) || fail "no new client resumed as B"
  grep -q "joined .* as user B (lockstep)" b2.log || fail "the new B client did not join the lockstep session"
  echo "lockstep: B dropped after it was killed, the session went on, a new B resumed"
  ;;
flood)
  serve serve.log --seconds 40
  sleep 0.5
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 \
      --summary quiet.json >quiet.log 2>&1 || fail "the join on the quiet server failed"
  quiet_ms=$(field quiet.json join_ms)
  rm -rf "$POSESYNTH_CACHE_DIR"  # the same scene again, not from the cache
  "$FLOOD" "$PORT" 12 >flood.log 2>&1 &
  sleep 1.5
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 \
      --connect-timeout 20 --summary flood.json >join_flood.log 2>&1 || fail "the join under the flood failed"
  flood_ms=$(field flood.json join_ms)
  echo "join: $quiet_ms ms on the quiet server, $flood_ms ms under the flood"
  python3 -c "import sys; q, f = float(sys.argv[1]), float(sys.argv[2]); sys.exit(0 if f < q + 1000 else 1)" \
      "$quiet_ms" "$flood_ms" || fail "the flood cost the join more than a second ($quiet_ms -> $flood_ms ms)"
  ;;
cache)
  # The client's cache folder: bounded (the least recently used scene goes), nothing in the temp
  # folder, and a join killed and started again is the same client coming back (its token).
  export POSESYNTH_CACHE_MAX_MB=4 TMPDIR="$WORK/tmp"; mkdir -p "$TMPDIR"
  serve serve.log --seconds 40
  sleep 0.5
  "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --realtime --seconds 20 >a1.log 2>&1 &
  a=$!
  for _ in $(seq 50); do grep -q "joined 127" a1.log && break; sleep 0.2; done
  sleep 1
  kill -9 $a; wait $a 2>/dev/null
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 --summary a2.json \
      >a2.log 2>&1 || fail "a join restarted after kill -9 was refused (its stale connection held the user)"
  grep -q "user A: its client came back .*(session token)" serve.log || fail "the server did not recognise A"
  grep -q "not sent again" a2.log || fail "the restarted join did not use its cached scene"
  ls "$TMPDIR" | grep -q posesynth-join && fail "a posesynth-join folder was left in the temp folder"
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as B --headless --frames 5 >b.log 2>&1 \
      || fail "B's join failed"
  bundles=$(ls "$POSESYNTH_CACHE_DIR/scenes" | grep -c '\.bundle$')
  (( bundles == 1 )) || fail "$bundles scenes kept in a 4 MiB cache (A's 1.8 MB and B's 3.0 MB, bundle and files, do not both fit)"
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 --summary a3.json \
      >a3.log 2>&1 || fail "A's third join failed"
  (( $(field a3.json scene_bytes) > 200000 )) || fail "A's evicted scene was not sent again"
  echo "cache: restarted join recognised, its scene from the cache; bounded to one scene; no temp folders"
  ;;
rejoin)
  # Join, leave, join again at once through the same relay: the server sees each client at the
  # relay's address and port, so whatever it still sent for the last connection reached the next
  # (a disconnect resent for a second ended a new connection: another attempt, ~0.5 s).
  serve serve.log --seconds 60
  timeout 70 "$RELAY" "$RPORT" "$PORT" 0 0 55 1 >relay.log 2>&1 &
  serving serve.log
  for i in 1 2 3 4; do
    timeout 30 "$P" join "127.0.0.1:$RPORT" --key-file session.key --as A --headless --frames 20 \
        --summary "j$i.json" >"j$i.log" 2>&1 || fail "join $i through the relay failed"
    line=$(grep -o "joined in .*attempt(s)" "j$i.log") || fail "join $i logged no join line"
    attempts=$(sed 's/.*, \([0-9]*\) attempt(s)/\1/' <<<"$line")
    echo "join $i: $line (join_ms $(field "j$i.json" join_ms))"
    (( attempts == 1 )) || fail "join $i needed $attempts connection attempts through the relay"
    grep -q "lost the server" "j$i.log" && fail "join $i lost the server (cut by the last connection)"
  done
  for _ in $(seq 40); do (( $(grep -c "^net: user A left" serve.log) == 4 )) && break; sleep 0.05; done
  (( $(grep -c "^net: user A left" serve.log) == 4 )) || fail "the server did not see each client leave"
  grep -q "stale connection retired" serve.log && fail "a clean leave left a stale connection to retire"
  echo "rejoin: 4 joins in a row through one relay, one attempt each"
  ;;
damaged)
  serve serve.log --seconds 40
  serving serve.log
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 >first.log 2>&1 \
      || fail "the first join failed"
  file=$(ls "$POSESYNTH_CACHE_DIR/files" | head -n 1)
  [[ -n $file ]] || fail "the first join kept no scene file (its motion file)"
  python3 -c "import sys; p = sys.argv[1]; b = bytearray(open(p, 'rb').read()); b[len(b) // 2] ^= 0x5a; open(p, 'wb').write(b)" \
      "$POSESYNTH_CACHE_DIR/files/$file"
  timeout 30 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 5 --summary again.json \
      >again.log 2>&1 || fail "the join with a damaged cached file failed"
  grep "is damaged" again.log | grep -q "$file" || fail "no line names the damaged file $file"
  grep -q "$file fetched again and replaced" again.log || fail "the damaged file was not fetched again"
  python3 -c "import hashlib, sys; d = hashlib.blake2b(open(sys.argv[1], 'rb').read(), digest_size=32).hexdigest(); sys.exit(0 if d == sys.argv[2] else 1)" \
      "$POSESYNTH_CACHE_DIR/files/$file" "$file" || fail "the cached file $file was not replaced by a good copy"
  echo "damaged: $(grep -o 'scene file .* fetched again.*' again.log); join_ms $(field again.json join_ms)"
  ;;
*) fail "unknown case '$CASE'" ;;
esac
echo "1 passed, 0 failed"
