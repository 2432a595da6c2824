#!/usr/bin/env bash
# The retarget defaults chosen on the validation half only (EVALUATION.md,
# "How the defaults were chosen"): MakeHuman head -> ICT face with the issue's
# five examples, every region count and soft-border width of the grid, scored
# on the validation half of scripts/fidelity_split.tsv (the mirrored shapes
# and the training examples left out): the mean held-out error and the drift
# of the still vertices, each in % of the diagonal. Then the distance beyond
# which target triangles keep their rest shape (--keep-rest), for plain
# transfer and the default retarget.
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
base=(--source $D/makehuman/makehuman_head.glb --target $target --markers $D/markers_makehuman_head_to_ict_face.txt
      --pairs $pairs --backend cpu --quiet)
common=("${base[@]}" --correspondence "$out/mh-ict_face.corr")
# Left out of the score: the training shapes, the shapes mirroring makes of
# them, and the test half.
test_half=$(awk -F'\t' '!/^#/ && $1 == "test" {gsub(/\+/, ",", $3); out = out (out ? "," : "") $3} END {print out}' \
  scripts/fidelity_split.tsv)
exclude="jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L,browInnerUp_R,eyeBlink_R,mouthSmile_R,$test_half"
# The mean over the vertices the reference moves (a set the result cannot
# change; docs/evaluate.md) comes last, beside the mean over moving vertices.
validation() {  # RESULT -> "count mean drift reference-moving-mean"
  $K evaluate --result "$1" --reference $target --pairs $pairs --exclude "$exclude" --report "${1%.glb}.json" > /dev/null
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
print("%d %.4f %.4f %.4f" % (sum(1 for s in r["shapes"] if not s.get("combination")), r["mean_of_means_percent"],
      r["mean_drift_percent"], r["mean_of_reference_moving_means_percent"]))' "${1%.glb}.json"
}
$K transfer "${common[@]}" --out "$out/transfer.glb" > /dev/null
echo "plain transfer: validation shapes, mean, drift, where the reference moves: $(validation "$out/transfer.glb")"
printf '%-8s %-8s %-10s %-10s %s\n' regions soft "mean" "drift" "where the reference moves"
for count in ${COUNTS:-18 36 72 128}; do
  for soft in ${SOFTS:-0 0.1 0.2 0.3 0.5}; do
    $K retarget "${common[@]}" --examples $examples --region-count "$count" --soft-border "$soft" \
      --out "$out/r-$count-$soft.glb" > /dev/null
    read -r _ mean drift reference_moving <<< "$(validation "$out/r-$count-$soft.glb")"
    printf '%-8s %-8s %-10s %-10s %s\n' "$count" "$soft" "$mean" "$drift" "$reference_moving"
  done
done
printf '%-10s %-22s %s\n' keep-rest "transfer mean, drift" "retarget mean, drift"
for keep in ${KEEPS:-0 0.01 0.02 0.04}; do
  corr=(--correspondence "$out/mh-ict_face-keep-$keep.corr" --keep-rest "$keep")
  $K transfer "${base[@]}" "${corr[@]}" --out "$out/t-keep-$keep.glb" > /dev/null
  $K retarget "${base[@]}" "${corr[@]}" --examples $examples --out "$out/r-keep-$keep.glb" > /dev/null
  read -r _ tmean tdrift _ <<< "$(validation "$out/t-keep-$keep.glb")"
  read -r _ rmean rdrift _ <<< "$(validation "$out/r-keep-$keep.glb")"
  printf '%-10s %-22s %s\n' "$keep" "$tmean $tdrift" "$rmean $rdrift"
done
# The same on the spike character's validation half (ICT face -> ICT full
# head, scripts/fidelity_split_spikes.tsv), where the source has no surface
# under the target's neck, scalp and mouth socket.
spike_examples=jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L
spike_exclude="$spike_examples,eyeBlink_R,mouthSmile_R,browInnerUp_R,$(awk -F'\t' '!/^#/ && $1 == "test" {out = out (out ? "," : "") $2} END {print out}' scripts/fidelity_split_spikes.tsv)"
spike_validation() {  # RESULT -> "count mean drift worst"
  $K evaluate --result "$1" --reference $D/ict/ict.glb --exclude "$spike_exclude" --report "${1%.glb}.json" > /dev/null
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
print("%d %.4f %.4f %.2f%%" % (sum(1 for s in r["shapes"] if not s.get("combination")), r["mean_of_means_percent"],
      r["mean_drift_percent"], r["worst_vertex_percent"]))' "${1%.glb}.json"
}
spike=(--source $D/ict/ict_face.glb --target $D/ict/ict.glb --markers scripts/markers_ict_face_to_head.txt --backend cpu
       --quiet)
echo "spike character, validation half"
printf '%-10s %-30s %s\n' keep-rest "transfer mean, drift, worst" "retarget mean, drift, worst"
for keep in ${KEEPS:-0 0.01 0.02 0.04}; do
  corr=(--correspondence "$out/spikes-keep-$keep.corr" --keep-rest "$keep")
  $K transfer "${spike[@]}" "${corr[@]}" --out "$out/st-keep-$keep.glb" > /dev/null
  $K retarget "${spike[@]}" "${corr[@]}" --examples $spike_examples --out "$out/sr-keep-$keep.glb" > /dev/null
  read -r _ tmean tdrift tworst <<< "$(spike_validation "$out/st-keep-$keep.glb")"
  read -r _ rmean rdrift rworst <<< "$(spike_validation "$out/sr-keep-$keep.glb")"
  printf '%-10s %-30s %s\n' "$keep" "$tmean $tdrift $tworst" "$rmean $rdrift $rworst"
done
# The share of pose-space weights in each triangle's blend weights
# (--pose-space, host/method/pose_space_weights.h), with the other defaults:
# on the issue's five, on the five `keysmith suggest` picks (their mirrored
# shapes left out as well) and on the spike character, each validation half.
suggested=mouthLeft,jawOpen,jawLeft,mouthSmileLeft,noseSneerRight
suggested_exclude="mouthLeft,mouthRight,jawOpen,jawLeft,jawRight,mouthSmile_L,mouthSmile_R,noseSneer_R,noseSneer_L,$test_half"
echo "pose-space share, validation halves (mean, drift)"
printf '%-8s %-18s %-18s %-18s %-18s %s\n' share "issue's five" "suggested five" "spike character" "mean of the three" \
  "the two MakeHuman sets where the reference moves"
for share in ${SHARES:-0 0.25 0.5 0.75 1}; do
  $K retarget "${common[@]}" --examples $examples --pose-space "$share" --out "$out/p-issue-$share.glb" > /dev/null
  read -r _ imean idrift iref <<< "$(validation "$out/p-issue-$share.glb")"
  $K retarget "${common[@]}" --examples $suggested --pose-space "$share" --out "$out/p-suggest-$share.glb" > /dev/null
  read -r _ smean sdrift sref <<< "$(exclude=$suggested_exclude validation "$out/p-suggest-$share.glb")"
  $K retarget "${spike[@]}" --correspondence "$out/spikes-keep-0.01.corr" --keep-rest 0.01 --examples $spike_examples \
    --pose-space "$share" --out "$out/sp-$share.glb" > /dev/null
  read -r _ pmean pdrift _ <<< "$(spike_validation "$out/sp-$share.glb")"
  printf '%-8s %-18s %-18s %-18s %-18.4f %s\n' "$share" "$imean $idrift" "$smean $sdrift" "$pmean $pdrift" \
    "$(python3 -c "print(($imean + $smean + $pmean) / 3)")" "$iref $sref"
done
