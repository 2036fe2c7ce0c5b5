#!/usr/bin/env bash
# The main job on the embedded default: one 300 s episode on the simulated rig
# (Play-Doh, target T4.0, Highest-Point / Target / no shrink), then its result next to
# the real rig's runs of the same condition (when ../shared is there).
# Extra arguments are Hydra overrides, e.g. `bash scripts/run.sh material=plasticine`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out="outputs/runs/demo"
rm -rf "$out"
.venv/bin/dough run hydra.run.dir="$out" "$@"
real="../shared/reference/robotic-dough-shaping/logs/exp01"
sources=("$out")
[ -d "$real" ] && sources+=("$real")
.venv/bin/dough report "${sources[@]}" --out "$out/report" >/dev/null
section() {  # print one "## ..." section of the report
  awk -v head="$1" '/^## /{on = index($0, head) == 4} on && !/^!\[/' "$out/report/report.md"
}
echo
if [ -d "$real" ]; then section "Simulated vs real"; else section "Runs"; fi
echo "plot: $out/report.png   planned-roll frames: $out/planned/   recording: $out/recording.mcap"
echo "full report: $out/report/report.md"
