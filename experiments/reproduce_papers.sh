#!/usr/bin/env bash
# Reproduce the papers' experiments: N seeded trials per scenario, then the report in results/.
#   experiments/reproduce_papers.sh                  # 20 platform trials
#   experiments/reproduce_papers.sh platform corner  # both scenarios
# Environment: TRIALS (default 20), WORKERS (default 2), OUT (default runs/experiments).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
set +e
TRIALS="${TRIALS:-20}"
WORKERS="${WORKERS:-2}"
OUT="${OUT:-runs/experiments}"
scenarios=("${@:-platform}")
report_args=()
for scenario in "${scenarios[@]}"; do
    python -m palm_bringup.trials --scenario "$scenario" --trials "$TRIALS" --workers "$WORKERS" \
        --output "$OUT/$scenario"
    report_args+=(--trials "$OUT/$scenario")
done
python -m palm_bringup.report "${report_args[@]}" --output results
