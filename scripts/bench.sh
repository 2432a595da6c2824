#!/usr/bin/env bash
# The benchmark matrix of BENCHMARKS.md: each backend on the full ICT head with
# ICT's 57 expressions and with 1000 generated expressions, one process each.
#   bash scripts/bench.sh [OUT_DIR]     (needs ../shared/data and a build)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/bench}"
mkdir -p "$out"
lavapipe=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
export VK_ICD_FILENAMES="${VK_ICD_FILENAMES:-$lavapipe}"
# Start-up: the dynamic loading a short command pays (50 runs of --help).
start=$(date +%s.%N)
for _ in $(seq 50); do build/tools/keysmith --help > /dev/null; done
echo "== start-up: keysmith --help, $(echo "($(date +%s.%N) - $start) * 1000 / 50" | bc -l | xargs printf '%.1f') ms per run"
for shapes in arkit generated:1000; do
  for backend in cpu vulkan; do
    echo "== $backend, $shapes"
    build/tools/bench --backend $backend --shapes $shapes --json "$out/${backend}_${shapes/:/_}.json"
  done
done
