#!/usr/bin/env bash
# Set up everything (idempotent) and run the main job: one full trial of a scenario with a
# recorded MCAP bag and a printed summary. Extra arguments go to the bringup (see --help).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
# Seed 3 is the demonstration trial (docs/policy.md lists the success rate over seeds); a --seed
# given on the command line comes later and wins, and --seeds S1,S2,... runs those instead.
seed=(--seed 3)
for arg in "$@"; do
  if [[ $arg == --seeds* ]]; then seed=(); fi
done
exec "$ROOT/ros_ws/install/palm_bringup/lib/palm_bringup/bringup" --trial "${seed[@]}" --output "$ROOT/runs" "$@"
