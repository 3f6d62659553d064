#!/usr/bin/env bash
# The README's robustness maps: a small sweep per scenario (3 x 2 cells x 3 seeds, about 7 min
# each on the project's 2-core machine), then their report in results/sweeps/.
#   experiments/sweep_maps.sh                  # both scenarios
#   experiments/sweep_maps.sh platform         # one
# Environment: TRIALS (seeds per cell, default 3), OUT (default runs/sweeps), and any run_trials
# option in RUN_TRIALS_ARGS (e.g. "--address head:6379" for a cluster, with OUT on a shared disk).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
set +e
TRIALS="${TRIALS:-3}"
OUT="${OUT:-runs/sweeps}"
declare -A SWEEPS=(
    [platform]="--sweep box_mass=0.5,1.0,2.0 --sweep palm_friction=0.5,1.0"
    # the corner box's mass within the supported 0.3-0.8 kg (palm_common.corner_box; the maps in
    # results/sweeps/ were made with 0.25 before that range, which the simulator now refuses)
    [corner]="--sweep palm_friction=0.1,0.2,0.4 --sweep box_mass=0.3,0.5"
)
scenarios=("${@:-platform corner}")
read -r -a scenarios <<< "${scenarios[*]}"
report_args=()
for scenario in "${scenarios[@]}"; do
    # shellcheck disable=SC2086 # the sweep options are words
    python -m palm_bringup.trials --scenario "$scenario" --trials "$TRIALS" ${SWEEPS[$scenario]} \
        ${RUN_TRIALS_ARGS:-} --output "$OUT/$scenario"
    report_args+=(--trials "$OUT/$scenario")
done
python -m palm_bringup.report "${report_args[@]}" --output results/sweeps
