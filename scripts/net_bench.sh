#!/usr/bin/env bash
# The network benchmark with real processes (docs/network.md, "Measured with real processes"):
# posesynth serve, N posesynth join --headless clients on loopback, the first one behind the lossy
# relay (posesynth_net_relay), at 0/10/20 % loss with 0/30/60 ms jitter and at 10 % / 30 ms with
# bursts of 5-10 lost datagrams (LINKS picks some), with 2 and 8 clients. Per case, two sessions,
# each started once the server listens: one with an empty client cache (the relayed client's join
# time, as it and as the server measured it, and every client's scene bytes) and one with the cache warm (a rejoin's scene bytes; the datagram sizes of the streams,
# counted by the relay from 2 s on). Prints a Markdown table.
# Usage: scripts/net_bench.sh [BUILD_DIR] [SECONDS] [CLIENT_COUNTS]   (default: build 5 "2 8"; about
# 5 minutes on a 2-core machine, most of it the eight lavapipe-rendering clients)
set -uo pipefail
BUILD=${1:-build}; SECONDS_STREAM=${2:-5}; COUNTS=${3:-2 8}
SRC=$(cd "$(dirname "$0")/.." && pwd)
P=$BUILD/bin/posesynth; RELAY=$BUILD/tests/posesynth_net_relay
[[ -x $P && -x $RELAY ]] || { echo "build posesynth and posesynth_net_relay in $BUILD first" >&2; exit 2; }
export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
WORK=$(mktemp -d); trap 'kill $(jobs -p) 2>/dev/null; [[ -n ${KEEP:-} ]] || rm -rf "$WORK"' EXIT  # KEEP=1: keep the logs
PORT=7660; RPORT=7661
"$P" serve --new-key "$WORK/key" >/dev/null

eight() {  # 8 remote users in four co-embodied pairs, each replaying a clip
  local clips=(01_01 01_03 Boxing_Toes 01_01 01_03 Boxing_Toes 01_01 01_03)
  echo 'version = 1'; echo 'name = "eight clients"'; echo 'rate_hz = 90'; echo '[poses]'
  for u in 0 1 2 3 4 5 6 7; do echo "u$u = \"humanoid\""; done
  for p in 0 1 2 3; do echo "f$p = \"humanoid\""; done
  for u in 0 1 2 3 4 5 6 7; do printf '[[converters]]\nname = "ik%s"\ntype = "ik"\nuser = "U%s"\noutput = "u%s"\n' $u $u $u; done
  for p in 0 1 2 3; do
    printf '[[converters]]\nname = "mix%s"\ntype = "mixer"\ninputs = ["u%s", "u%s"]\noutput = "f%s"\nweights = { u%s = 0.5, u%s = 0.5 }\n' \
      $p $((2*p)) $((2*p+1)) $p $((2*p)) $((2*p+1))
  done
  printf '[session]\nmax_clients = 8\n'
  for u in 0 1 2 3 4 5 6 7; do
    printf '[users.U%s]\nsource = "remote"\nheadless_motion = "/usr/share/assimp/models/BVH/%s.bvh"\n' $u "${clips[$u]}"
  done
  for p in 0 1 2 3; do printf '[[avatars]]\npose = "f%s"\n' $p; done
}
eight >"$WORK/eight.toml"

field() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['network'].get(sys.argv[2], 0))" "$1" "$2"; }

session() {  # $1 experiment, $2 users (space separated), $3 loss, $4 jitter, $5 tag, rest: join options
  local exp=$1 users=$2 loss=$3 jitter=$4 tag=$5; shift 5
  "$P" serve "$exp" --key-file "$WORK/key" --port $PORT --seconds 60 --summary "$WORK/serve_$tag.json" \
      >"$WORK/serve_$tag.log" 2>&1 &
  local server=$!
  "$RELAY" $RPORT $PORT "$loss" "$jitter" $((SECONDS_STREAM + 8)) 11 --report "$WORK/sizes_$tag.txt" \
      --report-after 2 "${BURSTS[@]}" >"$WORK/relay_$tag.log" 2>&1 &
  local relay=$!
  # The joins start once the server listens (it builds every user's scene first): a join's time
  # is the link's, not the server's start-up.
  for _ in $(seq 200); do grep -q "^serving " "$WORK/serve_$tag.log" && break; sleep 0.05; done
  local pids=() first=1
  for u in $users; do
    local to=$PORT; (( first )) && to=$RPORT; first=0
    timeout 90 "$P" join "127.0.0.1:$to" --key-file "$WORK/key" --as "$u" --headless --connect-timeout 40 "$@" \
        --summary "$WORK/${tag}_$u.json" >"$WORK/${tag}_$u.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p"; done
  wait $relay
  kill $server 2>/dev/null; wait $server 2>/dev/null
}

echo "| clients | link (loss, jitter) | join of the relayed client (empty cache), client / server | scene per client | rejoin's scene (cache warm) | rig datagram, median | Pose frame datagram, median (per Pose: median / mean) |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for n in $COUNTS; do
  if (( n == 2 )); then exp=$SRC/config/experiments/network/coembodiment_live.toml; users="A B"; poses=3
  else exp=$WORK/eight.toml; users="U0 U1 U2 U3 U4 U5 U6 U7"; poses=12; fi
  # LINKS="0.2 60": only that link; "0.1 30 bursts": with bursts of 5-10 lost datagrams
  IFS=, read -ra links <<<"${LINKS:-0 0,0.1 30,0.2 60,0.1 30 bursts}"
  for link in "${links[@]}"; do
    read -r loss jitter burst <<<"$link"
    BURSTS=(); [[ $burst == bursts ]] && BURSTS=(--bursts 0.04 5 10)
    tag=c${n}_${loss}_${jitter}${burst:+_bursts}
    export POSESYNTH_CACHE_DIR=$WORK/cache_$tag
    session "$exp" "$users" "$loss" "$jitter" "${tag}_cold" --frames 5
    session "$exp" "$users" "$loss" "$jitter" "${tag}_warm" --realtime --seconds "$SECONDS_STREAM"
    first=${users%% *}
    join_ms=$(field "$WORK/${tag}_cold_$first.json" join_ms)
    server_ms=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['network']['users'][sys.argv[2]]['join_ms'][0])" \
        "$WORK/serve_${tag}_cold.json" "$first" 2>/dev/null || echo nan)
    scenes=$(for u in $users; do field "$WORK/${tag}_cold_$u.json" scene_bytes; done | sort -n | awk 'NR==1{lo=$1} {hi=$1} END{printf "%.1f-%.1f kB", lo/1000, hi/1000}')
    rejoin=$(field "$WORK/${tag}_warm_$first.json" scene_bytes)
    rig=$(awk '$1=="to_server"{print $6}' "$WORK/sizes_${tag}_warm.txt")
    frame=$(awk '$1=="to_client"{print $6}' "$WORK/sizes_${tag}_warm.txt")
    mean=$(awk '$1=="to_client"{printf "%.0f", $4}' "$WORK/sizes_${tag}_warm.txt")
    per=$(python3 -c "print(round(${frame:-0} / $poses, 1), '/', round(${mean:-0} / $poses, 1))")
    printf '| %s | %s %%, 0-%s ms%s | %.0f / %.0f ms | %s | %s B | %s B | %s B (%s B) |\n' "$n" "$(python3 -c "print(int($loss*100))")" \
      "$jitter" "${burst:+, bursts}" "$join_ms" "$server_ms" "$scenes" "$rejoin" "$rig" "$frame" "$per"
  done
done
