#!/usr/bin/env bash
# Our autopilot (default and the lab's tuning) and the real ArduSub's stock controllers, each flying our plant
# in the same current, through the same steps and helix, scored on the plant's truth; then one report.
#   ../shared/tools/ardusub/in-netns examples/ardusub_vs_ours.sh [OUT]      (ArduSub binds every interface)
# OUT (default lab_reports/ardusub_vs_ours) gets each run's JSON and the comparison (report.md + PNG).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-lab_reports/ardusub_vs_ours}
TOOLS=$(realpath "${ARDUSUB_TOOLS:-../shared/tools/ardusub}")
ROOT=$(pwd)
CURRENT=0.08,0.08,0.08          # rov-lab helix's default: 10 m of drift on each axis over the helix
HELIX="--radius 10 --depth-per-rad 0.2 --turns 1 --speed 0.5"
mkdir -p "$OUT"
pids=()
cleanup() { for p in "${pids[@]:-}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; pids=(); }
trap cleanup EXIT
wait_log() { for _ in $(seq 600); do grep -q "$2" "$1" 2>/dev/null && return 0; sleep 0.1; done; echo "no '$2' in $1" >&2; return 1; }

ours() {   # ours LABEL NAME [--params FILE]
    local label=$1 name=$2; shift 2
    for what in ${WHAT:-step helix}; do
        rm -rf "$OUT/store-$name"
        .venv/bin/rov-vehicle --speedup 20 --mavlink udpout:127.0.0.1:14600 --current $CURRENT \
            --store "$OUT/store-$name" "$@" > "$OUT/$name-$what.log" 2>&1 & pids+=($!)
        wait_log "$OUT/$name-$what.log" "running at"
        extra=""; [ "$what" = helix ] && extra=$HELIX
        .venv/bin/rov-lab $what --connect udpin:127.0.0.1:14600 --label "$label" $extra \
            --json "$OUT/$name-$what.json" --out "$OUT/$name-$what"
        cleanup
    done
}

ardusub() {
    for what in ${WHAT:-step helix}; do
        .venv/bin/rov-vehicle --ardupilot-json --current $CURRENT > "$OUT/ardusub-$what.log" 2>&1 & pids+=($!)
        wait_log "$OUT/ardusub-$what.log" "ArduPilot JSON physics on udp"
        (cd "$OUT" && exec "$TOOLS/ardusub" --model JSON:127.0.0.1 --speedup 100 -I0 -w \
            --defaults "$TOOLS/defaults/sub-6dof.parm,$ROOT/params/ardusub_json.parm" \
            --home 33.810313,-118.393867,0,0 > "ardusub-sitl-$what.log" 2>&1) & pids+=($!)
        wait_log "$OUT/ardusub-sitl-$what.log" "Waiting for connection"
        extra=""; [ "$what" = helix ] && extra=$HELIX
        .venv/bin/rov-lab $what --connect tcp:127.0.0.1:5760 --label "ArduSub (stock)" $extra \
            --json "$OUT/ardusub-$what.json" --out "$OUT/ardusub-$what"
        cleanup
    done
}

[ -n "${SKIP_OURS:-}" ] || ours "ours (default)" ours-default
[ -n "${SKIP_OURS:-}" ] || ours "ours (tuned)" ours-tuned --params params/tuned_bluerov2_heavy.parm
ardusub
.venv/bin/rov-lab compare "$OUT"/ours-default-step.json "$OUT"/ours-tuned-step.json "$OUT"/ardusub-step.json \
    "$OUT"/ours-default-helix.json "$OUT"/ours-tuned-helix.json "$OUT"/ardusub-helix.json --out "$OUT/compare"
