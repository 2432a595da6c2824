#!/usr/bin/env bash
# The benchmark matrix of BENCHMARKS.md: on the full ICT head, each backend
# with ICT's 57 expressions and with 1,000 and 10,000 generated expressions,
# transfer and retarget, one process per job (so each peak memory is that
# job's), and the start-up of a short command. "retarget" is the default
# (the amplitude on plain transfer); "mapping" is retarget with --correction
# mapping (the paper's per-triangle mappings, pose-space share 0.5).
#   bash scripts/bench.sh [OUT_DIR]     (needs a build; the characters from data/, or $KEYSMITH_DATA)
# Set BACKENDS (default "cpu vulkan reference") or SIZES (default
# "arkit generated:1000 generated:10000") to run part of it; the reference
# backend skips 10,000 shapes (about ten minutes on two cores).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/bench}"
mkdir -p "$out"
lavapipe=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
export VK_ICD_FILENAMES="${VK_ICD_FILENAMES:-$lavapipe}"
echo "== $(date -u +%Y-%m-%dT%H:%MZ) on $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"

# Start-up: the dynamic loading a short command pays (50 runs of --help).
start=$(date +%s.%N)
for _ in $(seq 50); do build/tools/keysmith --help > /dev/null; done
echo "== start-up: keysmith --help, $(echo "($(date +%s.%N) - $start) * 1000 / 50" | bc -l | xargs printf '%.1f') ms per run"

for backend in ${BACKENDS:-cpu vulkan reference}; do
  for shapes in ${SIZES:-arkit generated:1000 generated:10000}; do
    [ "$backend" = reference ] && [ "$shapes" = generated:10000 ] && continue
    for command in transfer retarget mapping; do
      echo "== $backend, $shapes, $command"
      if [ "$command" = mapping ]; then set -- --command retarget --correction mapping; else set -- --command "$command"; fi
      build/tools/bench --backend "$backend" --shapes "$shapes" "$@" \
        --json "$out/${backend}_${shapes/:/_}_${command}.json"
    done
  done
done
