#!/usr/bin/env bash
# The latency table of docs/network.md ("Self view", "Measured with the real processes"): own
# motion -> display and partner Pose age at display, median / p99, for self_view = "local" and
# "server", at 0 / 10 / 20 % loss with 0-0 / 0-30 / 0-60 ms of jitter, with 2 and 8 clients, and
# the same path in one process. Real processes on loopback: `posesynth serve`, N `posesynth join
# --headless --realtime` clients (simulated headsets replaying their clips), the first client
# behind `posesynth_net_relay` at the link's loss and jitter (both ways), the others direct
# (the link "direct": no relay at all, the clean loopback).
# 2 clients: the live experiment (A and B); 8 clients: four co-embodied pairs (U0..U7, each
# replaying a CMU clip). Per (clients, self_view) a first short session on a clean relay fills the
# clients' scene cache, so the measured sessions join without the scene. One process: `posesynth
# run --headless --realtime` with the same users (one headset, the others clips): its
# pose_to_display is both the own motion's and every partner's age (all in the same frame).
# Sessions run one after another (never two at once), the PoseSynth processes under `nice` (the
# relay not: it is the link); the 1-minute load average is recorded with each row. Prints a
# Markdown table.
# Usage: tests/net/self_view_bench.sh [BUILD_DIR] [SECONDS] [CLIENT_COUNTS]   (default: build 5 "2 8")
#   env: LINKS="direct,0 0,0.1 30,0.2 60" (loss jitter_ms, comma separated; "direct": no relay),
#        VIEWS="local server",
#        PORT=7560 (and PORT+1 for the relay), RESOLUTION=96x96 (the simulated eyes, per eye: small,
#        so that lavapipe renders at 90 Hz on a small machine), KEEP=1 (keep the work folder).
# About 4 minutes with the defaults.
set -uo pipefail
BUILD=${1:-build}; SECONDS_RUN=${2:-5}; COUNTS=${3:-2 8}
SRC=$(cd "$(dirname "$0")/../.." && pwd)
P=$BUILD/bin/posesynth; RELAY=$BUILD/tests/posesynth_net_relay
[[ -x $P && -x $RELAY ]] || { echo "build posesynth, posesynth_xr_sim and posesynth_net_relay in $BUILD first" >&2; exit 2; }
P=$(cd "$(dirname "$P")" && pwd)/posesynth; RELAY=$(cd "$(dirname "$RELAY")" && pwd)/posesynth_net_relay
export VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
export POSESYNTH_SIM_RESOLUTION=${RESOLUTION:-96x96}
PORT=${PORT:-7560}; RPORT=$((PORT + 1))
WORK=$(mktemp -d); trap 'kill $(jobs -p) 2>/dev/null; [[ -n ${KEEP:-} ]] || rm -rf "$WORK"' EXIT
[[ -n ${KEEP:-} ]] && echo "work folder: $WORK" >&2
"$P" serve --new-key "$WORK/key" >/dev/null || exit 1
LIVE=$SRC/config/experiments/network/coembodiment_live.toml
CLIPS=(01_01 01_03 Boxing_Toes 01_01 01_03 Boxing_Toes 01_01 01_03)
BVH=/usr/share/assimp/models/BVH

eight() {  # $1 self_view; $2 "remote" (the session) or "one" (one process: U0 a headset, the rest clips)
  echo 'version = 1'; echo 'name = "eight clients"'; echo 'rate_hz = 90'; echo '[poses]'
  for u in 0 1 2 3 4 5 6 7; do echo "u$u = \"humanoid\""; done
  for p in 0 1 2 3; do echo "f$p = \"humanoid\""; done
  for u in 0 1 2 3 4 5 6 7; do printf '[[converters]]\nname = "ik%s"\ntype = "ik"\nuser = "U%s"\noutput = "u%s"\n' $u $u $u; done
  for p in 0 1 2 3; do
    printf '[[converters]]\nname = "mix%s"\ntype = "mixer"\ninputs = ["u%s", "u%s"]\noutput = "f%s"\nweights = { u%s = 0.5, u%s = 0.5 }\n' \
      $p $((2*p)) $((2*p+1)) $p $((2*p)) $((2*p+1))
  done
  printf '[session]\nmax_clients = 8\nself_view = "%s"\n' "$1"
  for u in 0 1 2 3 4 5 6 7; do
    if [[ $2 == remote ]]; then
      printf '[users.U%s]\nsource = "remote"\nheadless_motion = "%s/%s.bvh"\n' $u "$BVH" "${CLIPS[$u]}"
    elif (( u == 0 )); then
      printf '[users.U0]\nsource = "headset"\nheadless_motion = "%s/%s.bvh"\n' "$BVH" "${CLIPS[0]}"
    else
      printf '[users.U%s]\nsource = "clip"\nclip = "%s/%s.bvh"\n' $u "$BVH" "${CLIPS[$u]}"
    fi
  done
  for p in 0 1 2 3; do printf '[[avatars]]\npose = "f%s"\n' $p; done
}

load1() { cut -d' ' -f1 /proc/loadavg; }

# One session: the others join first (directly) and run until the first client (behind the relay,
# or direct for the link "direct") has run its time, then are stopped (SIGINT: they write their
# summaries), so that every figure is taken while all the clients stream.
session() {  # $1 experiment, $2 users, $3 loss ("direct": no relay), $4 jitter, $5 tag, rest: join's time options
  local exp=$1 users=$2 loss=$3 jitter=$4 tag=$5; shift 5
  nice "$P" serve "$exp" --key-file "$WORK/key" --port "$PORT" --seconds 120 >"$WORK/serve_$tag.log" 2>&1 &
  local server=$! relay= to=$RPORT
  if [[ $loss == direct ]]; then
    to=$PORT
  else
    # The relay is the link: not niced, so that the machine's load does not add to its delays.
    "$RELAY" "$RPORT" "$PORT" "$loss" "$jitter" 110 11 >"$WORK/relay_$tag.log" 2>&1 &
    relay=$!
  fi
  sleep 0.5
  local first=${users%% *} others=() u
  for u in ${users#* }; do
    timeout 100 nice "$P" join "127.0.0.1:$PORT" --key-file "$WORK/key" --as "$u" --headless --connect-timeout 30 \
        --realtime --seconds 90 --summary "$WORK/${tag}_$u.json" >"$WORK/${tag}_$u.log" 2>&1 &
    others+=($!)
  done
  timeout 90 nice "$P" join "127.0.0.1:$to" --key-file "$WORK/key" --as "$first" --headless --connect-timeout 30 "$@" \
      --summary "$WORK/${tag}_$first.json" >"$WORK/${tag}_$first.log" 2>&1
  kill -INT "${others[@]}" 2>/dev/null
  for u in "${others[@]}"; do wait "$u"; done
  kill $relay "$server" 2>/dev/null; wait $relay "$server" 2>/dev/null
  load1 >"$WORK/${tag}.load"
}

IFS=, read -ra LINK_LIST <<<"${LINKS:-direct,0 0,0.1 30,0.2 60}"
VIEW_LIST=${VIEWS:-local server}
ROWS=()
echo "load average at the start: $(cut -d' ' -f1-3 /proc/loadavg)" >"$WORK/load_start"
for n in $COUNTS; do
  if (( n == 2 )); then users="A B"; else users="U0 U1 U2 U3 U4 U5 U6 U7"; fi
  for view in $VIEW_LIST; do
    exp=$WORK/exp_${n}_$view.toml
    if (( n == 2 )); then sed "s/^\[session\]$/[session]\nself_view = \"$view\"/" "$LIVE" >"$exp"
    else eight "$view" remote >"$exp"; fi
    export POSESYNTH_CACHE_DIR=$WORK/cache_${n}_$view
    session "$exp" "$users" 0 0 "c${n}_${view}_warmup" --frames 5   # fills the cache (the relay's port too)
    for link in "${LINK_LIST[@]}"; do
      read -r loss jitter <<<"$link"; jitter=${jitter:-0}
      tag=c${n}_${view}_${loss}_${jitter}
      session "$exp" "$users" "$loss" "$jitter" "$tag" --realtime --seconds "$SECONDS_RUN"
      ROWS+=("$n $view $loss $jitter $tag $users")
    done
  done
done
# One process, the same users: pose_to_display of the headset user.
nice "$P" run "$SRC/config/experiments/coembodiment_weighted.toml" --headless --realtime --seconds "$SECONDS_RUN" \
    --summary "$WORK/one_2.json" >"$WORK/one_2.log" 2>&1; load1 >"$WORK/one_2.load"
if [[ " $COUNTS " == *" 8 "* ]]; then
  eight local one >"$WORK/one_8.toml"
  nice "$P" run "$WORK/one_8.toml" --headless --realtime --seconds "$SECONDS_RUN" --summary "$WORK/one_8.json" \
      >"$WORK/one_8.log" 2>&1; load1 >"$WORK/one_8.load"
fi
printf '%s\n' "${ROWS[@]}" >"$WORK/rows"
python3 - "$WORK" "$COUNTS" <<'PY'
import json, os, sys
d, counts = sys.argv[1], sys.argv[2].split()
def load(name):
    f = os.path.join(d, name)
    return json.load(open(f)) if os.path.exists(f) else None
def fig(x):
    if isinstance(x, dict) and "median" in x: return "%.1f / %.1f" % (x["median"], x["p99"])
    if isinstance(x, dict) and "median_ms" in x: return "%.1f / %.1f" % (x["median_ms"], x["p99_ms"])
    return "not measured" if x is None else str(x)
def frame(j):
    return "%.1f" % j["stages"]["frame"]["median_ms"] if j and "frame" in j.get("stages", {}) else "?"
def loadOf(tag):
    f = os.path.join(d, tag + ".load")
    return open(f).read().strip() if os.path.exists(f) else "?"
print(open(os.path.join(d, "load_start")).read().strip() + "; at the end: " + " ".join(open("/proc/loadavg").read().split()[:3]))
print()
print("| clients | link of the relayed client (loss, jitter) | self_view | own motion → display, median / p99 ms: relayed client; a direct client | partner Pose age at display, median / p99 ms: at the relayed client (its partner); at the partner (the relayed user) | relayed client's buffers, median ms: Pose frames / partner's rigs | client frame, median ms (relayed / direct) | load (1 min) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for line in open(os.path.join(d, "rows")).read().split("\n"):
    if not line.strip(): continue
    n, view, loss, jitter, tag, *users = line.split()
    first, partner = users[0], users[1]
    a, b = load("%s_%s.json" % (tag, first)), load("%s_%s.json" % (tag, partner))
    link = "direct (no relay)" if loss == "direct" else "%d %%, 0–%s ms" % (round(float(loss) * 100), jitter)
    if not a or not b:
        print("| %s | %s | %s | not measured (a client wrote no summary: see its log) | | | | %s |" % (n, link, view, loadOf(tag)))
        continue
    na, nb = a["network"], b["network"]
    own = "%s; %s" % (fig(na.get("own_motion_to_display_ms")), fig(nb.get("own_motion_to_display_ms")))
    pa = na.get("partner_pose_age_ms", {}); pb = nb.get("partner_pose_age_ms", {})
    partner_age = "%s; %s" % (fig(pa.get(partner) if isinstance(pa, dict) else pa), fig(pb.get(first) if isinstance(pb, dict) else pb))
    jb = na.get("jitter_buffer_ms", {}); rb = na.get("rig_buffer_ms", {})
    rbp = rb.get(partner) if isinstance(rb, dict) else None
    buffers = "%s / %s" % ("%.1f" % jb["median"] if isinstance(jb, dict) else "?",
                           "%.1f" % rbp["median"] if isinstance(rbp, dict) else "none")
    shown = "" if na.get("self_view") == view else " (shown: %s)" % na.get("self_view")
    if na.get("reconnects"): shown += " (the relayed client lost the server and rejoined %d×: the outage is in its figures)" % na["reconnects"]
    print("| %s | %s | %s%s | %s | %s | %s | %s / %s | %s |" % (n, link, view, shown, own, partner_age, buffers, frame(a), frame(b), loadOf(tag)))
for n in counts:
    j = load("one_%s.json" % n)
    if j is None:
        print("| %s | one process | | not measured | | | | |" % n); continue
    st = j.get("stages", {}).get("pose_to_display")
    print("| %s | one process (`run --headless --realtime`, no network) | | %s (pose_to_display) | the same (every rig in the same frame) | none | %s | %s |" % (n, fig(st), frame(j), loadOf("one_" + n)))
PY
