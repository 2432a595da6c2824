#!/usr/bin/env bash
# Held-out fidelity on the shared cross-character pairs (EVALUATION.md):
# plain transfer against retarget with each weight solve and region choice,
# scored against the target's own shapes on the expressions left out of
# training.   bash scripts/fidelity.sh [OUT_DIR]   (needs ../shared/data, a build)
set -euo pipefail
cd "$(dirname "$0")/.."
K=build/tools/keysmith
D=../shared/data
out="${1:-out/fidelity}"
mkdir -p "$out"

run_pair() {  # label target markers pairs examples
  local label=$1 target=$2 markers=$3 pairs=$4 examples=$5
  local common=(--source $D/makehuman/makehuman_head.glb --target "$target" --markers "$markers" --pairs "$pairs"
                --correspondence "$out/$label.corr" --backend cpu)
  score() {
    printf '%-12s %-46s ' "$label" "$1"
    $K evaluate --result "$2" --reference "$target" --pairs "$pairs" --exclude "$examples" |
      awk '/mean over shapes/ {printf "%3s shapes  %s %%\n", $4, $5}'
  }
  $K transfer "${common[@]}" --out "$out/$label-transfer.glb" > /dev/null
  score "plain transfer" "$out/$label-transfer.glb"
  for weights in bounded clamped; do
    $K retarget "${common[@]}" --examples "$examples" --weights $weights --regions one \
      --out "$out/$label-one-$weights.glb" > /dev/null
    score "retarget, 1 region, $weights" "$out/$label-one-$weights.glb"
  done
  for count in 18 72; do
    $K retarget "${common[@]}" --examples "$examples" --region-count $count --soft-border 0 \
      --out "$out/$label-$count-hard.glb" > /dev/null
    score "retarget, $count automatic regions, hard borders" "$out/$label-$count-hard.glb"
  done
  for weights in bounded clamped; do
    $K retarget "${common[@]}" --examples "$examples" --weights $weights \
      --out "$out/$label-default-$weights.glb" > /dev/null
    score "retarget, 72 regions, soft 0.3, $weights" "$out/$label-default-$weights.glb"
  done
}

run_pair mh-ict_face $D/ict/ict_face.glb $D/markers_makehuman_head_to_ict_face.txt $D/pairs_makehuman_head_to_ict.tsv \
  jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp
run_pair mh-godette $D/godette/godette_face.glb $D/markers_makehuman_head_to_godette.txt \
  $D/pairs_makehuman_head_to_godette.tsv blink_left,ah,ih,uu,ee
