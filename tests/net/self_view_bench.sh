#!/usr/bin/env bash
# Own motion and partner Pose age at display, self_view = "local" vs "server": a real
# `posesynth serve` of the live experiment and two `posesynth join --headless --realtime` clients
# on loopback (simulated headsets, 90 Hz), then the same path in one process (`posesynth run
# --headless --realtime`, its pose_to_display). Prints a markdown table (docs/network.md, "Self view").
# Usage: self_view_bench.sh POSESYNTH SOURCE_DIR WORK_DIR PORT [SECONDS]
set -uo pipefail
P=$1; SRC=$2; WORK=$3; PORT=$4; SECONDS_RUN=${5:-10}
EXP="$SRC/config/experiments/network/coembodiment_live.toml"
rm -rf "$WORK"; mkdir -p "$WORK"; cd "$WORK" || exit 1
trap 'kill $(jobs -p) 2>/dev/null' EXIT
"$P" serve --new-key session.key >/dev/null || exit 1
for view in local server; do
  sed "s/^\[session\]$/[session]\nself_view = \"$view\"/" "$EXP" >"live_$view.toml"
  timeout 120 "$P" serve "live_$view.toml" --key-file session.key --port "$PORT" --seconds $((SECONDS_RUN + 6)) \
      >"serve_$view.log" 2>&1 &
  server=$!
  sleep 0.5
  for u in A B; do
    timeout 120 "$P" join "127.0.0.1:$PORT" --key-file session.key --as $u --headless --realtime \
        --seconds "$SECONDS_RUN" --summary "${u}_$view.json" >"${u}_$view.log" 2>&1 &
  done
  wait %2 %3 2>/dev/null
  kill $server 2>/dev/null; wait $server 2>/dev/null
  PORT=$((PORT + 1))
done
timeout 120 "$P" run "$SRC/config/experiments/coembodiment_weighted.toml" --headless --realtime \
    --seconds "$SECONDS_RUN" --summary one_process.json >one_process.log 2>&1
python3 - "$WORK" <<'PY'
import json, os, sys
d = sys.argv[1]
def fig(x):
    if not isinstance(x, dict): return str(x)
    return "%.1f / %.1f" % (x.get("median", x.get("median_ms", 0)), x.get("p99", x.get("p99_ms", 0)))
print("load average: %.1f %.1f %.1f" % os.getloadavg())
print("| self_view | client | own motion → display, median / p99 ms | partner Pose age at display, median / p99 ms | jitter buffer, median / p99 ms | oldest rig → display (pose_age_at_display), median / p99 ms | the client's frame, median ms |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for view in ("local", "server"):
    for u in ("A", "B"):
        f = os.path.join(d, "%s_%s.json" % (u, view))
        if not os.path.exists(f):
            print("| %s | %s | no summary (see %s_%s.log) | | | |" % (view, u, u, view)); continue
        j = json.load(open(f))
        n = j["network"]
        frame = j.get("stages", {}).get("frame", {}).get("median_ms", 0)
        partners = n.get("partner_pose_age_ms", {})
        partner = "; ".join("%s %s" % (k, fig(v)) for k, v in partners.items()) if isinstance(partners, dict) else str(partners)
        print("| %s (shown: %s) | %s | %s | %s | %s | %s | %.1f |" % (view, n.get("self_view"), u, fig(n.get("own_motion_to_display_ms")),
              partner, fig(n.get("jitter_buffer_ms")), fig(n.get("pose_age_at_display_ms")), frame))
f = os.path.join(d, "one_process.json")
if os.path.exists(f):
    s = json.load(open(f))
    st = s.get("stages", s).get("pose_to_display", {})
    fr = s.get("stages", {}).get("frame", {}).get("median_ms", 0)
    print("| one process (`run --headless --realtime`) | A and B | %s (pose_to_display) | same frame | none | | %.1f |" % (fig(st), fr))
PY
