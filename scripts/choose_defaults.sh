#!/usr/bin/env bash
# The per-triangle mappings' own defaults (retarget --correction mapping; the
# default correction is chosen by scripts/defaults_rule.py), chosen on the
# validation half only (EVALUATION.md, "How the defaults were chosen"): MakeHuman head -> ICT face with the issue's
# five examples, every region count and soft-border width of the grid, scored
# on the validation half of scripts/fidelity_split.tsv (the mirrored shapes
# and the training examples left out): the mean held-out error and the drift
# of the still vertices, each in % of the diagonal, and the mean where the
# reference moves. Then the distance beyond which target triangles keep their
# rest shape (--keep-rest), for plain transfer and the default retarget; then
# the region choice, the pose-space share and the mirror mode on three
# validation halves.
#   bash scripts/choose_defaults.sh [OUT_DIR]   (needs a build; the characters from data/, or $KEYSMITH_DATA)
set -euo pipefail
cd "$(dirname "$0")/.."
K=build/tools/keysmith
D="${KEYSMITH_DATA:-data}"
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
    $K retarget "${common[@]}" --correction mapping --examples $examples --region-count "$count" --soft-border "$soft" \
      --out "$out/r-$count-$soft.glb" > /dev/null
    read -r _ mean drift reference_moving <<< "$(validation "$out/r-$count-$soft.glb")"
    printf '%-8s %-8s %-10s %-10s %s\n' "$count" "$soft" "$mean" "$drift" "$reference_moving"
  done
done
printf '%-10s %-30s %s\n' keep-rest "transfer mean, drift, ref. moves" "retarget mean, drift, ref. moves"
for keep in ${KEEPS:-0 0.01 0.02 0.04}; do
  corr=(--correspondence "$out/mh-ict_face-keep-$keep.corr" --keep-rest "$keep")
  $K transfer "${base[@]}" "${corr[@]}" --out "$out/t-keep-$keep.glb" > /dev/null
  $K retarget "${base[@]}" --correction mapping "${corr[@]}" --examples $examples --out "$out/r-keep-$keep.glb" > /dev/null
  read -r _ tmean tdrift tref <<< "$(validation "$out/t-keep-$keep.glb")"
  read -r _ rmean rdrift rref <<< "$(validation "$out/r-keep-$keep.glb")"
  printf '%-10s %-30s %s\n' "$keep" "$tmean $tdrift $tref" "$rmean $rdrift $rref"
done
# The same on the spike character's validation half (ICT face -> ICT full
# head, scripts/fidelity_split_spikes.tsv), where the source has no surface
# under the target's neck, scalp and mouth socket.
spike_examples=jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L
spike_exclude="$spike_examples,eyeBlink_R,mouthSmile_R,browInnerUp_R,$(awk -F'\t' '!/^#/ && $1 == "test" {out = out (out ? "," : "") $2} END {print out}' scripts/fidelity_split_spikes.tsv)"
spike_validation() {  # RESULT -> "count mean drift worst reference-moving-mean"
  $K evaluate --result "$1" --reference $D/ict/ict.glb --exclude "$spike_exclude" --report "${1%.glb}.json" > /dev/null
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
print("%d %.4f %.4f %.2f%% %.4f" % (sum(1 for s in r["shapes"] if not s.get("combination")), r["mean_of_means_percent"],
      r["mean_drift_percent"], r["worst_vertex_percent"], r["mean_of_reference_moving_means_percent"]))' "${1%.glb}.json"
}
spike=(--source $D/ict/ict_face.glb --target $D/ict/ict.glb --markers scripts/markers_ict_face_to_head.txt --backend cpu
       --quiet)
echo "spike character, validation half"
printf '%-10s %-38s %s\n' keep-rest "transfer mean, drift, worst, ref. moves" "retarget mean, drift, worst, ref. moves"
for keep in ${KEEPS:-0 0.01 0.02 0.04}; do
  corr=(--correspondence "$out/spikes-keep-$keep.corr" --keep-rest "$keep")
  $K transfer "${spike[@]}" "${corr[@]}" --out "$out/st-keep-$keep.glb" > /dev/null
  $K retarget "${spike[@]}" --correction mapping "${corr[@]}" --examples $spike_examples --out "$out/sr-keep-$keep.glb" > /dev/null
  read -r _ tmean tdrift tworst tref <<< "$(spike_validation "$out/st-keep-$keep.glb")"
  read -r _ rmean rdrift rworst rref <<< "$(spike_validation "$out/sr-keep-$keep.glb")"
  printf '%-10s %-38s %s\n' "$keep" "$tmean $tdrift $tworst $tref" "$rmean $rdrift $rworst $rref"
done
# The choices that change every retarget, each on three validation halves:
# the issue's five, the five `keysmith suggest` picks (their mirrored shapes
# left out as well) and the spike character. Per half: the mean over moving
# vertices, the drift, and the mean where the reference moves; then each
# mean over the three halves. Defaults are chosen on the last column (where
# the reference moves: a result cannot lower it by moving more vertices).
suggested=mouthLeft,jawOpen,jawLeft,mouthSmileLeft,noseSneerRight
suggested_exclude="mouthLeft,mouthRight,jawOpen,jawLeft,jawRight,mouthSmile_L,mouthSmile_R,noseSneer_R,noseSneer_L,$test_half"
three_halves() {  # LABEL RETARGET-OPTIONS...
  local label=$1 tag
  shift
  tag=$(echo "$*" | tr -c 'a-z0-9.\n' '_')
  $K retarget "${common[@]}" --correction mapping --examples $examples "$@" --out "$out/h-issue-$tag.glb" > /dev/null
  read -r _ imean idrift iref <<< "$(validation "$out/h-issue-$tag.glb")"
  $K retarget "${common[@]}" --correction mapping --examples $suggested "$@" --out "$out/h-suggest-$tag.glb" > /dev/null
  read -r _ smean sdrift sref <<< "$(exclude=$suggested_exclude validation "$out/h-suggest-$tag.glb")"
  $K retarget "${spike[@]}" --correction mapping --correspondence "$out/spikes-keep-0.01.corr" --keep-rest 0.01 --examples $spike_examples \
    "$@" --out "$out/h-spike-$tag.glb" > /dev/null
  read -r _ pmean pdrift _ pref <<< "$(spike_validation "$out/h-spike-$tag.glb")"
  printf '%-34s %-22s %-22s %-22s %s\n' "$label" "$imean $idrift $iref" "$smean $sdrift $sref" "$pmean $pdrift $pref" \
    "$(python3 -c "print('%.4f %.4f' % (($imean + $smean + $pmean) / 3, ($iref + $sref + $pref) / 3))")"
}
echo "validation halves: mean, drift, where the reference moves; means of the three"
printf '%-34s %-22s %-22s %-22s %s\n' option "issue's five" "suggested five" "spike character" "mean, where moving"
# Plain transfer on the same halves, for scale.
$K transfer "${common[@]}" --out "$out/h-issue-transfer.glb" > /dev/null
$K transfer "${spike[@]}" --correspondence "$out/spikes-keep-0.01.corr" --keep-rest 0.01 --out "$out/h-spike-transfer.glb" > /dev/null
read -r _ imean idrift iref <<< "$(validation "$out/h-issue-transfer.glb")"
read -r _ smean sdrift sref <<< "$(exclude=$suggested_exclude validation "$out/h-issue-transfer.glb")"
read -r _ pmean pdrift _ pref <<< "$(spike_validation "$out/h-spike-transfer.glb")"
printf '%-34s %-22s %-22s %-22s %s\n' "plain transfer" "$imean $idrift $iref" "$smean $sdrift $sref" "$pmean $pdrift $pref" \
  "$(python3 -c "print('%.4f %.4f' % (($imean + $smean + $pmean) / 3, ($iref + $sref + $pref) / 3))")"
# Regions (--regions), with the other defaults.
three_halves "one region (default)" --regions one
three_halves "18 automatic regions, soft 0.3" --regions auto
three_halves "18 automatic regions, hard" --regions auto --soft-border 0
# The share of pose-space weights in each triangle's blend weights
# (--pose-space, host/method/pose_space_weights.h), then the mirror mode.
for share in ${SHARES:-0 0.25 0.5 0.75 1}; do
  three_halves "pose-space share $share" --pose-space "$share"
done
for mirror in own blend off; do
  three_halves "mirror $mirror" --mirror "$mirror"
done
