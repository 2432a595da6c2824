#!/usr/bin/env bash
# Set-up, build, then the main job on the bundled example (README, "Quick
# start"): retarget ICT-FaceKit expressions from one identity onto another
# with five artist examples, plain transfer for comparison, and the error of
# both against the target's own shapes on the 15 held-out expressions.
#   bash scripts/run_example.sh [OUT_DIR]      (default: out/)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out="${1:-out}"
mkdir -p "$out"
ex=examples/ict_face
lavapipe=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
export VK_ICD_FILENAMES="${VK_ICD_FILENAMES:-$lavapipe}"
./build/tools/keysmith retarget --source $ex/source.glb --target $ex/target.glb \
  --out "$out/retarget.glb" --report "$out/retarget.json"
./build/tools/keysmith transfer --source $ex/source.glb --target $ex/target.glb \
  --out "$out/transfer.glb" --report "$out/transfer.json"
./build/tools/keysmith evaluate --result "$out/retarget.glb" --baseline "$out/transfer.glb" \
  --reference $ex/reference.glb --training $ex/target.glb --report "$out/evaluation.json"
