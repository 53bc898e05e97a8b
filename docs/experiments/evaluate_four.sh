#!/usr/bin/env bash
# Greedy evaluation of one policy on the four training scenarios, as the success claims in
# docs/training.md are made: 500 episodes per scenario on scene seed 0 (never a training seed),
# two scenarios at a time (one per core). Writes OUT/LABEL-<scenario>.json and prints one line
# per scenario with success and its 95 % interval and the collision rates by kind.
#   docs/experiments/evaluate_four.sh POLICY.pt LABEL [OUT_DIR] [EPISODES]
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 POLICY.pt LABEL [OUT_DIR] [EPISODES]" >&2
    exit 2
fi
policy=$1 label=$2 out=${3:-runs/eval} episodes=${4:-500}
pedsimkit=${PEDSIMKIT:-pedsimkit}
mkdir -p "$out"
run() {  # scenario; on failure prints the evaluation's last line (its one-line error)
    OMP_NUM_THREADS=1 "$pedsimkit" evaluate "$policy" --scenario "$1" --episodes "$episodes" \
        --seed 0 --json "$out/$label-$1.json" > "$out/$label-$1.log" 2>&1 \
        || { echo "$1: $(tail -n 1 "$out/$label-$1.log")" >&2; return 1; }
}
pair() {  # two scenarios side by side; returns 2 (set -e: the script exits 2) if either fails
    run "$1" & local first=$!
    run "$2" & local second=$!
    local status=0
    wait "$first" || status=2
    wait "$second" || status=2
    return $status
}
pair random-orca circular-orca
pair random-sfm circular-sfm
python3 - "$out" "$label" <<'PY'
import json, sys
out, label = sys.argv[1], sys.argv[2]
for scenario in ("random-orca", "circular-orca", "random-sfm", "circular-sfm"):
    s = json.load(open(f"{out}/{label}-{scenario}.json"))
    low, high = s["success_rate_ci95"]
    print(f"{scenario:14s} success {s['success_rate']:.3f} [{low:.3f}, {high:.3f}]"
          f"  timeout {s['timeout_rate']:.3f}  collisions: pedestrian {s['collision_pedestrian_rate']:.3f}"
          f" obstacle {s['collision_obstacle_rate']:.3f} robot {s['collision_robot_rate']:.3f}"
          f"  ({s['episodes']} episodes, {s['wall_time_s']:.0f} s)")
PY
