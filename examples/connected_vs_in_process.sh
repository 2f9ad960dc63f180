#!/usr/bin/env bash
# Our autopilot flown by `rov-lab step|helix --connect` (a real rov-vehicle, MAVLink, the truth from Zenoh) and the
# very same flights `--in-process` (gcs_tools/lab/local.py: the same code on our SimulatedVehicle, same seed and
# water), then one report: the connected figures against the in-process ones (docs/ardupilot.md).
#   examples/connected_vs_in_process.sh [OUT]        (no ArduSub: nothing here binds more than loopback)
# OUT (default lab_reports/connected_vs_in_process) gets each run's JSON and the comparison (report.md + PNG).
# SEEDS="1 2 3" (default) are the in-process seeds flown besides the vehicle's own, the seed-to-seed spread.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-lab_reports/connected_vs_in_process}
SEED=0                            # rov-vehicle's default
CURRENT=0.08,0.08,0.08            # as examples/ardusub_vs_ours.sh
WORLD="--current $CURRENT"
HELIX="--radius 10 --depth-per-rad 0.2 --turns 1 --speed 0.5"
SPEEDUP=${SPEEDUP:-10}
mkdir -p "$OUT"
pids=()
cleanup() { for p in "${pids[@]:-}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; pids=(); }
trap cleanup EXIT
wait_log() { for _ in $(seq 600); do grep -q "$2" "$1" 2>/dev/null && return 0; sleep 0.1; done; echo "no '$2' in $1" >&2; return 1; }

for what in ${WHAT:-step helix}; do
    extra=""; [ "$what" = helix ] && extra=$HELIX
    rm -rf "$OUT/store-$what"
    .venv/bin/rov-vehicle --speedup "$SPEEDUP" --mavlink udpout:127.0.0.1:14610 --zenoh-listen tcp/127.0.0.1:7457 \
        --seed $SEED $WORLD --store "$OUT/store-$what" -w > "$OUT/vehicle-$what.log" 2>&1 & pids+=($!)
    wait_log "$OUT/vehicle-$what.log" "running at"
    .venv/bin/rov-lab $what --connect udpin:127.0.0.1:14610 --zenoh tcp/127.0.0.1:7457 --label "connected, seed $SEED" \
        $extra --json "$OUT/connected-$what.json" --out "$OUT/connected-$what" --quiet
    cleanup
    # from the vehicle time the connected run began at (its vehicle drifted, disarmed, until rov-lab was up)
    start=$(.venv/bin/python -c 'import json, sys; print(json.load(open(sys.argv[1]))["offsets"]["start_time_s"])' \
        "$OUT/connected-$what.json")
    for seed in $SEED ${SEEDS:-1 2 3}; do
        .venv/bin/rov-lab $what --in-process --seed "$seed" $WORLD --start-time "$start" \
            --label "in-process, seed $seed" $extra \
            --json "$OUT/in-process-$what-$seed.json" --out "$OUT/in-process-$what-$seed" --quiet
    done
done
runs=()
for what in ${WHAT:-step helix}; do
    runs+=("$OUT/connected-$what.json")
    for seed in $SEED ${SEEDS:-1 2 3}; do runs+=("$OUT/in-process-$what-$seed.json"); done
done
.venv/bin/rov-lab compare "${runs[@]}" --out "$OUT/compare"
