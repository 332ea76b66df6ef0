#!/usr/bin/env bash
# posesynth serve + two posesynth join --headless on loopback, as processes, end to end:
#  1. lockstep: both clients record the same Poses, frame for frame, and a second session with the
#     same clients reproduces them exactly;
#  2. the command-line faults: wrong key, unknown and taken users, no server, port in use, bad
#     flags, each with its message and exit code; the server keeps serving the others.
# Usage: serve_join.sh POSESYNTH SOURCE_DIR WORK_DIR BASE_PORT
set -uo pipefail
P=$1; SRC=$2; WORK=$3; PORT=$4
EXP="$SRC/config/experiments/network/coembodiment_live.toml"
rm -rf "$WORK"; mkdir -p "$WORK"; cd "$WORK" || exit 1
export POSESYNTH_CACHE_DIR="$WORK/cache"  # the join client's cache: this test's own
fail() { echo "FAIL: $*"; for f in *.log; do echo "--- $f"; tail -n 30 "$f"; done; exit 1; }
trap 'kill $(jobs -p) 2>/dev/null' EXIT
"$P" serve --new-key session.key >/dev/null || fail "--new-key"
"$P" serve --new-key other.key >/dev/null || fail "--new-key (other)"
FRAMES=45

session() {  # $1: tag; a lockstep session of FRAMES ticks
  local tag=$1
  timeout 120 "$P" serve "$EXP" --key-file session.key --port "$PORT" --lockstep --frames "$FRAMES" \
      --summary "serve_$tag.json" >"serve_$tag.log" 2>&1 &
  local server=$!
  sleep 0.5
  timeout 120 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames "$FRAMES" \
      --record "a_$tag.csv" --summary "a_$tag.json" >"a_$tag.log" 2>&1 &
  local a=$!
  timeout 120 "$P" join "127.0.0.1:$PORT" --key-file session.key --as B --headless --frames "$FRAMES" \
      --record "b_$tag.csv" --summary "b_$tag.json" >"b_$tag.log" 2>&1
  local rb=$?
  wait $a; local ra=$?
  wait $server; local rs=$?
  [[ $ra == 0 && $rb == 0 && $rs == 0 ]] || fail "session $tag: exit codes server $rs, A $ra, B $rb"
}

session one
session two
# The session's ticks (frames past the server's last tick show its last Poses): frame, pose, joint,
# values (not the client's own time).
fused() { grep ',fused,' "$1" | awk -F, -v n="$FRAMES" '$1 < n' | cut -d, -f1,3-; }
rows=$(fused a_one.csv | wc -l)
(( rows == FRAMES * 67 )) || fail "client A recorded $rows fused rows for $FRAMES ticks"
cmp -s <(fused a_one.csv) <(fused b_one.csv) || fail "clients A and B saw different fused Poses in lockstep"
cmp -s <(fused a_one.csv) <(fused a_two.csv) || fail "a second lockstep session did not reproduce the first"
moving=$(fused a_one.csv | awk -F, '$3=="RightLowerArm"{print $4}' | sort -u | wc -l)
(( moving > 5 )) || fail "the fused arm does not move ($moving distinct values)"
python3 - "$WORK" <<'PY' || fail "summaries"
import json, sys, os
d = sys.argv[1]
for who in ("a_one", "b_one"):
    n = json.load(open(os.path.join(d, who + ".json")))["network"]
    assert n["role"] == "client" and n["lockstep"], n
    for key in ("round_trip_ms", "clock_offset_ms", "pose_age_at_display_ms", "packets_lost",
                "bytes_per_second_in", "bytes_per_second_out"):
        assert key in n, (who, key)
    assert n["bytes_per_second_in"] > 0 and n["bytes_per_second_out"] > 0, n
s = json.load(open(os.path.join(d, "serve_one.json")))["network"]
assert s["role"] == "server" and s["joins"] == 2, s
PY
echo "lockstep: both clients identical, reproduced exactly ($rows fused rows each)"

# The faults, against one server that keeps serving user A throughout.
timeout 60 "$P" serve "$EXP" --key-file session.key --port "$PORT" --seconds 12 >serve_faults.log 2>&1 &
server=$!
sleep 0.5
timeout 60 "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --realtime --seconds 6 \
    --summary a_faults.json >a_faults.log 2>&1 &
a=$!
sleep 1.5
expect() {  # $1 expected exit code, $2 text expected in stderr, rest: the command
  local code=$1 text=$2; shift 2
  "$@" >fault.out 2>fault.err; local got=$?
  [[ $got == "$code" ]] || fail "'$*': exit $got, expected $code: $(cat fault.err)"
  grep -qF -- "$text" fault.err || fail "'$*': stderr lacks '$text': $(cat fault.err)"
}
expect 4 "does not hold this session's key" "$P" join "127.0.0.1:$PORT" --key-file other.key --as B --headless --frames 3
expect 4 "no remote user 'Z'" "$P" join "127.0.0.1:$PORT" --key-file session.key --as Z --headless --frames 3
expect 4 "already taken" "$P" join "127.0.0.1:$PORT" --key-file session.key --as A --headless --frames 3
expect 3 "cannot listen on UDP port $PORT" "$P" serve "$EXP" --key-file session.key --port "$PORT" --frames 3
expect 3 "no PoseSynth server answers" "$P" join "127.0.0.1:$((PORT + 1))" --key-file session.key --connect-timeout 0.5 --headless --frames 3
expect 2 "a session key is needed" "$P" join "127.0.0.1:$PORT" --headless --frames 3
expect 2 "is not a port number" "$P" join "127.0.0.1:99999" --key-file session.key --headless --frames 3
expect 2 "--remote: the experiment has no user 'Q'" "$P" serve "$EXP" --key-file session.key --remote Q --frames 3
wait $a; ra=$?
[[ $ra == 0 ]] || fail "user A's client did not carry on through the faults (exit $ra)"
python3 -c "import json,sys; n=json.load(open('a_faults.json'))['network']; assert n['pose_age_at_display_ms']['samples'] > 0, n" \
  || fail "client A received no Poses while the faults went on"
wait $server
grep -q "refused" serve_faults.log || fail "the server log does not show the refusals"
echo "faults: clear messages and exit codes; the server kept serving user A"
echo "1 passed, 0 failed"
