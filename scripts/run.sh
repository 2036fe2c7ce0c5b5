#!/usr/bin/env bash
# The main job on the embedded default: one 300 s episode on the simulated rig
# (Play-Doh, target T4.0, Highest-Point / Target / no shrink), then its result.
# Extra arguments are Hydra overrides, e.g. `bash scripts/run.sh material=plasticine`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out="outputs/runs/demo"
rm -rf "$out"
.venv/bin/dough run hydra.run.dir="$out" "$@"
.venv/bin/dough report "$out" --out "$out/report" >/dev/null
echo
cat "$out/report/report.md"
echo
echo "plot: $out/report.png   planned-roll frames: $out/planned/   recording: $out/recording.mcap"
