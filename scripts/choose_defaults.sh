#!/usr/bin/env bash
# The retarget defaults chosen on the validation half only (EVALUATION.md,
# "How the defaults were chosen"): MakeHuman head -> ICT face with the issue's
# five examples, every region count and soft-border width of the grid, scored
# on the validation half of scripts/fidelity_split.tsv (the mirrored shapes
# and the training examples left out): the mean held-out error and the drift
# of the still vertices, each in % of the diagonal.
#   bash scripts/choose_defaults.sh [OUT_DIR]   (needs ../shared/data and a build)
set -euo pipefail
cd "$(dirname "$0")/.."
K=build/tools/keysmith
D=../shared/data
out="${1:-out/choose_defaults}"
mkdir -p "$out"
exec 2> >(grep -v '^note: ' >&2)
target=$D/ict/ict_face.glb
pairs=$D/pairs_makehuman_head_to_ict.tsv
examples=jawOpen,eyeBlinkLeft,mouthSmileLeft,mouthPucker,browInnerUp
common=(--source $D/makehuman/makehuman_head.glb --target $target --markers $D/markers_makehuman_head_to_ict_face.txt
        --pairs $pairs --correspondence "$out/mh-ict_face.corr" --backend cpu --quiet)
# Left out of the score: the training shapes, the shapes mirroring makes of
# them, and the test half.
test_half=$(awk -F'\t' '!/^#/ && $1 == "test" {gsub(/\+/, ",", $3); out = out (out ? "," : "") $3} END {print out}' \
  scripts/fidelity_split.tsv)
exclude="jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L,browInnerUp_R,eyeBlink_R,mouthSmile_R,$test_half"
validation() {  # RESULT -> "count mean drift"
  $K evaluate --result "$1" --reference $target --pairs $pairs --exclude "$exclude" --report "${1%.glb}.json" > /dev/null
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
print("%d %.4f %.4f" % (sum(1 for s in r["shapes"] if not s.get("combination")), r["mean_of_means_percent"],
      r["mean_drift_percent"]))' "${1%.glb}.json"
}
$K transfer "${common[@]}" --out "$out/transfer.glb" > /dev/null
echo "plain transfer: validation shapes, mean, drift: $(validation "$out/transfer.glb")"
printf '%-8s %-8s %-10s %s\n' regions soft "mean" "drift"
for count in ${COUNTS:-18 36 72 128}; do
  for soft in ${SOFTS:-0 0.1 0.2 0.3 0.5}; do
    $K retarget "${common[@]}" --examples $examples --region-count "$count" --soft-border "$soft" \
      --out "$out/r-$count-$soft.glb" > /dev/null
    read -r _ mean drift <<< "$(validation "$out/r-$count-$soft.glb")"
    printf '%-8s %-8s %-10s %s\n' "$count" "$soft" "$mean" "$drift"
  done
done
