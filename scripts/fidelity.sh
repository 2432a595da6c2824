#!/usr/bin/env bash
# Held-out fidelity on the shared cross-character pairs (EVALUATION.md):
# plain transfer against retarget with each weight solve, region choice and
# use of mirrored examples, scored against the target's own shapes on the
# expressions left out of training, for the issue's five examples and for the
# five `keysmith suggest` picks, and with the picks `suggest --have` adds to the
# issue's five; and the spike character (ICT face -> full head).
#   bash scripts/fidelity.sh [OUT_DIR]   (needs a build and python3; the characters from data/, or $KEYSMITH_DATA)
set -euo pipefail
cd "$(dirname "$0")/.."
K=build/tools/keysmith
D="${KEYSMITH_DATA:-data}"
out="${1:-out/fidelity}"
mkdir -p "$out"
# keysmith's notes (shapes with no reference shape, ...) go to stderr; the
# tables do not need them. Errors and warnings still show.
exec 2> >(grep -v '^note: ' >&2)

# The halves of a pair's fixed split (scripts/fidelity_split.tsv for MakeHuman
# -> ICT face, scripts/fidelity_split_ict_to_makehuman.tsv for ICT ->
# MakeHuman) as comma lists of target shapes ("A+B" targets as both parts):
# defaults are chosen on validation (scripts/defaults_rule.py), the tables
# report test.
split_half_targets() {  # HALF SPLIT_FILE
  awk -F'\t' -v want="$1" '!/^#/ && $1 == want {gsub(/\+/, ",", $3); out = out (out ? "," : "") $3} END {print out}' "$2"
}
split_of() {  # PAIR -> its split file, or nothing
  case "$1" in
    mh-ict_face) echo scripts/fidelity_split.tsv ;;
    ict-mh) echo scripts/fidelity_split_ict_to_makehuman.tsv ;;
  esac
}
validation_targets=$(split_half_targets validation scripts/fidelity_split.tsv)
test_targets=$(split_half_targets test scripts/fidelity_split.tsv)

# report_scores EVALUATE_JSON: over the shapes scored (docs/evaluate.md;
# combinations of shapes are not counted): count; the mean where the
# reference moves (the headline); over all vertices the relative L2 error
# pooled over the shapes, the same after each shape's best scale and the mean
# of that scale; the drift of the still vertices; the worst vertex and the
# shapes with vertices more than 3% off; the mean over moving vertices
# (secondary: a result that moves still vertices a little lowers it).
report_scores() {
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
n = sum(1 for s in r["shapes"] if not s.get("combination"))
print("%2d %.4f %6.2f%% %6.2f%% %.3f %.4f %5.2f%% %2d  %.4f" % (n, r["mean_of_reference_moving_means_percent"],
      r["pooled_relative_l2_percent"], r["mean_scaled_relative_l2_percent"], r["mean_best_scale"],
      r["mean_drift_percent"], r["worst_vertex_percent"], r["shapes_with_far_vertices"], r["mean_of_means_percent"]))' "$1"
}
# brief_scores EVALUATE_JSON: count, where the reference moves, relative L2, drift.
brief_scores() {
  python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["result"]
n = sum(1 for s in r["shapes"] if not s.get("combination"))
print("%2d %.4f %6.2f%% %.4f" % (n, r["mean_of_reference_moving_means_percent"], r["pooled_relative_l2_percent"],
      r["mean_drift_percent"]))' "$1"
}

# score LABEL METHOD RESULT EXCLUDE MIRRORED: every held-out shape as a user
# gets it (the mirrored ones included); then, without the mirrored shapes,
# the validation half and the test half of the pair's split (brief_scores,
# report_scores). A pair without a split (Godette: one shape held out that is
# no mirror image) shows "-" for validation and all its unmirrored shapes as
# test.
score() {
  local all validation="   -" other_half="" split
  split=$(split_of "$pair")
  $K evaluate --result "$3" --reference "$target" --pairs "$pairs" --exclude "$4" --report "${3%.glb}-all.json" > /dev/null
  all=$(brief_scores "${3%.glb}-all.json")
  if [ -n "$split" ]; then
    $K evaluate --result "$3" --reference "$target" --pairs "$pairs" \
      --exclude "$4${5:+,$5},$(split_half_targets test "$split")" --report "${3%.glb}-validation.json" > /dev/null
    validation=$(brief_scores "${3%.glb}-validation.json")
    other_half=",$(split_half_targets validation "$split")"
  fi
  $K evaluate --result "$3" --reference "$target" --pairs "$pairs" --exclude "$4${5:+,$5}$other_half" \
    --report "${3%.glb}-test.json" > /dev/null
  test=$(report_scores "${3%.glb}-test.json")
  printf '%-12s %-42s %-28s %-28s %s\n' "$1" "$2" "$all" "$validation" "$test"
}
# far_split RESULT... -- EVALUATE_ARGS: for each result, how many of its
# vertices more than 3% off move less than the artist's (motion the result
# lacks: an example would carry it) and how many farther (an overshoot: a
# spike of the solve, or a source that moves more than the target's artist);
# `keysmith evaluate`'s "short" (docs/evaluate.md).
far_split() {
  local results=()
  while [ "$1" != -- ]; do results+=("$1"); shift; done
  shift
  echo "# far vertices of the test half: short of the artist's motion, or overshoot"
  for result in "${results[@]}"; do
    printf '%-36s ' "$(basename "${result%.glb}")"
    $K evaluate --result "$result" --reference "$target" "$@" |
      awk '/far vertices,/ {print; found = 1} END {if (!found) print "no far vertices"}'
  done
}
header() {
  printf '%-12s %-42s %-28s %-28s %s\n' pair method "all (ref, rel. L2, drift)" "validation (the same)" \
    "test (ref, rel. L2, scaled, scale, drift, worst, >3%, mean over moving)"
}

# run_set LABEL EXAMPLES (source names) EXCLUDE (target names) MIRRORED (target
# names of the shapes mirroring makes), with target/markers/pairs set.
run_set() {
  local label=$1 examples=$2 exclude=$3 mirrored=$4
  local common=(--source "$source" --target "$target" --markers "$markers" --pairs "$pairs"
                --correspondence "$out/$pair.corr" --backend cpu --quiet)
  echo "# $label: examples $examples; mirrored: ${mirrored:-none}"
  echo "# held-out shapes, % of the diagonal: all as a user gets them; without the mirrored ones,"
  echo "# the validation half and the test half of the pair's split"
  header
  $K transfer "${common[@]}" --out "$out/$label-transfer.glb" > /dev/null
  score "$pair" "plain transfer" "$out/$label-transfer.glb" "$exclude" "$mirrored"
  # The default: the amplitude on plain transfer (EVALUATION.md, "How the
  # defaults were chosen"); its report feeds the far-from-examples check.
  $K retarget "${common[@]}" --examples "$examples" --out "$out/$label-default.glb" \
    --report "$out/$label-default.json" > /dev/null
  local row
  for row in "mapping, 1 region, pose-space 0.5:--correction mapping --pose-space 0.5" \
             "mapping, 1 region, pose-space 0:--correction mapping --pose-space 0" \
             "mapping, 18 soft regions, pose-space 0.5:--correction mapping --regions auto --pose-space 0.5" \
             "mapping, 1 region, mirror blend:--correction mapping --mirror blend" \
             "both (mappings, then amplitude):--correction both"; do
    local name=${row%%:*} tag
    tag=$(sed -e 's/--//g' -e 's/ /-/g' -e 's/\./_/g' <<< "${row#*:}")  # correction-mapping-pose-space-0_5
    # shellcheck disable=SC2086  # the row's options are words
    $K retarget "${common[@]}" --examples "$examples" ${row#*:} --out "$out/$label-$tag.glb" > /dev/null
    score "$pair" "$name" "$out/$label-$tag.glb" "$exclude" "$mirrored"
  done
  score "$pair" "retarget, default (amplitude)" "$out/$label-default.glb" "$exclude" "$mirrored"
  echo "# contact gaps of the default against plain transfer, % of the diagonal"
  $K evaluate --result "$out/$label-default.glb" --baseline "$out/$label-transfer.glb" --reference "$target" \
    --pairs "$pairs" --exclude "$exclude" | sed -n '/^contact gaps/,$p'
  echo "# the default against plain transfer, shape by shape: the test half (every shape not mirrored without a split)"
  local other_half="" split
  split=$(split_of "$pair")
  [ -n "$split" ] && other_half=",$(split_half_targets validation "$split")"
  $K evaluate --result "$out/$label-default.glb" --baseline "$out/$label-transfer.glb" --reference "$target" \
    --pairs "$pairs" --exclude "$exclude${mirrored:+,$mirrored}$other_half" | grep "worse than the baseline"
  far_split "$out/$label-transfer.glb" "$out/$label-default.glb" -- --pairs "$pairs" \
    --exclude "$exclude${mirrored:+,$mirrored}$other_half"
  echo "# does the far-from-examples share predict the gain? default / transfer error by share (not mirrored)"
  $K evaluate --result "$out/$label-default.glb" --baseline "$out/$label-transfer.glb" --reference "$target" \
    --pairs "$pairs" --exclude "$exclude${mirrored:+,$mirrored}" --report "$out/$label-own-eval.json" > /dev/null
  python3 - "$out/$label-default.json" "$out/$label-own-eval.json" <<'PY'
import json, sys
job, ev = (json.load(open(f)) for f in sys.argv[1:3])
share = {s["name"]: s.get("far_from_examples", {}).get("motion_share", 0.0) for s in job["shapes"]}
base = {s["name"]: s["mean_percent"] for s in ev["baseline"]["shapes"]}
for lo, hi in ((0.0, 0.5), (0.5, 0.9), (0.9, 1.01)):
    r = [s["mean_percent"] / base[s["name"]] for s in ev["result"]["shapes"]
         if not s.get("combination") and lo <= share[s["name"]] < hi and base[s["name"]] > 0]
    if r: print(f"far share {lo:.1f}-{min(hi, 1.0):.1f}: {len(r):2d} shapes, mean ratio {sum(r) / len(r):.3f}")
PY
  echo
}

# The five picks of `keysmith suggest` among the expressions the target has
# (source names), and their target names through the pairs file.
suggested() { $K suggest --source "$source" --count 5 --pairs "$pairs" | awk '/^retarget --examples/ {print $3}'; }
target_names() {  # comma list of source names -> comma list of target names (A+B splits as both)
  awk -F'\t' -v want="$1" 'BEGIN {n = split(want, w, ","); for (i = 1; i <= n; i++) keep[w[i]] = 1}
    !/^#/ && ($1 in keep) {gsub(/\+/, ",", $2); out = out (out ? "," : "") $2} END {print out}' "$pairs"
}
# Target names of the shapes that mirroring makes from a run's report.
mirrored_of() { python3 -c 'import json,sys; print(",".join(m["example"] for m in json.load(open(sys.argv[1])).get("mirror", {}).get("examples", [])))' "$1"; }

fidelity_pair() {  # PAIR SOURCE TARGET MARKERS PAIRS ISSUE_EXAMPLES(source names)
  pair=$1 source=$2 target=$3 markers=$4 pairs=$5
  local issue=$6 picks sorted_issue sorted_picks
  picks=$(suggested)
  sorted_issue=$(tr , '\n' <<< "$issue" | sort | paste -sd,)
  sorted_picks=$(tr , '\n' <<< "$picks" | sort | paste -sd,)
  local sets=("issue:$issue")
  if [ "$sorted_picks" = "$sorted_issue" ]; then
    echo "# $pair: keysmith suggest picks the issue's own five ($picks)"; echo
  else
    sets+=("suggest:$picks")
  fi
  for entry in "${sets[@]}"; do
    local name=${entry%%:*} examples=${entry#*:}
    local label="$pair-$name"
    # A first default run tells which shapes mirroring makes.
    $K retarget --source "$source" --target "$target" --markers "$markers" --pairs "$pairs" \
      --correspondence "$out/$pair.corr" --backend cpu --quiet --examples "$examples" --regions one \
      --out "$out/$label-probe.glb" --report "$out/$label-probe.json" > /dev/null
    run_set "$label" "$examples" "$(target_names "$examples")" "$(mirrored_of "$out/$label-probe.json")"
  done
}

fidelity_pair mh-ict_face $D/makehuman/makehuman_head.glb $D/ict/ict_face.glb $D/markers_makehuman_head_to_ict_face.txt $D/pairs_makehuman_head_to_ict.tsv \
  jawOpen,eyeBlinkLeft,mouthSmileLeft,mouthPucker,browInnerUp
# More examples (EVALUATION.md, "More examples"): the issue's five, then the
# picks `keysmith suggest --have` adds to them (three, then five), scored on
# the held-out shapes none of the ten covers, so that every row scores the
# same shapes. Runs after fidelity_pair mh-ict_face, on its pair and outputs.
more_examples() {
  local five=jawOpen,eyeBlinkLeft,mouthSmileLeft,mouthPucker,browInnerUp ten eight
  ten=$($K suggest --source "$source" --pairs "$pairs" --have "$five" --count 5 | awk '/^retarget --examples/ {print $3}')
  eight=$(cut -d, -f1-8 <<< "$ten")
  local common=(--source "$source" --target "$target" --markers "$markers" --pairs "$pairs"
                --correspondence "$out/$pair.corr" --backend cpu --quiet)
  $K retarget "${common[@]}" --examples "$eight" --out "$out/more-8.glb" > /dev/null
  $K retarget "${common[@]}" --examples "$ten" --out "$out/more-10.glb" --report "$out/more-10.json" > /dev/null
  local covered
  covered="$(target_names "$ten"),$(mirrored_of "$out/more-10.json")"
  echo "# more examples: the issue's five, then suggest --have's next picks ($ten)"
  echo "# held-out shapes none of the ten covers: count, where the reference moves, rel. L2, scaled, scale, drift, worst, >3%, mean"
  for half in validation test; do
    local other=$validation_targets
    [ $half = validation ] && other=$test_targets
    for entry in "plain transfer:$pair-issue-transfer" "retarget, 5 examples:$pair-issue-default" \
                 "retarget, 8 examples:more-8" "retarget, 10 examples:more-10"; do
      $K evaluate --result "$out/${entry#*:}.glb" --reference "$target" --pairs "$pairs" --exclude "$covered,$other" \
        --report "$out/more-scores.json" > /dev/null
      printf '%-10s %-22s %s\n' $half "${entry%%:*}" "$(report_scores "$out/more-scores.json")"
    done
  done
  echo
}
more_examples
fidelity_pair mh-godette $D/makehuman/makehuman_head.glb $D/godette/godette_face.glb $D/markers_makehuman_head_to_godette.txt \
  $D/pairs_makehuman_head_to_godette.tsv eyeBlinkLeft,viseme_aa,viseme_I,viseme_U,viseme_E
# The other way round: ICT-FaceKit identity 000 (full head) onto the MakeHuman
# head, MakeHuman's own shapes the reference. The markers are the shared
# MakeHuman -> ICT head markers with their columns swapped, the pairs the
# shared pairs file reversed (its two A+B entries left out: an ICT half alone
# is no MakeHuman shape). browInnerUp is one of those, so browDown_L takes its
# place among the issue's five.
awk '!/^#/ && NF >= 2 {print $2, $1, $3}' $D/markers_makehuman_head_to_ict.txt > "$out/markers_ict_to_makehuman_head.txt"
awk -F'\t' '!/^#/ && NF == 2 && $2 !~ /\+/ {print $2 "\t" $1}' $D/pairs_makehuman_head_to_ict.tsv \
  > "$out/pairs_ict_to_makehuman_head.tsv"
fidelity_pair ict-mh $D/ict/ict_identity000.glb $D/makehuman/makehuman_head.glb "$out/markers_ict_to_makehuman_head.txt" \
  "$out/pairs_ict_to_makehuman_head.tsv" jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browDown_L

# The spike character (EVALUATION.md, "Spikes"): ICT's face onto its own full
# head, whose neck, scalp and mouth socket (one piece with the lips) the
# face-only source lacks; scored against ICT's own full-head shapes on the
# halves of scripts/fidelity_split_spikes.tsv, with target triangles far from
# the source's surface kept at rest (the default) and copying their nearest
# source triangle (--keep-rest 0).
spike_half() { awk -F'\t' -v want="$1" '!/^#/ && $1 == want {out = out (out ? "," : "") $2} END {print out}' \
  scripts/fidelity_split_spikes.tsv; }
spike_score() {  # LABEL RESULT EXCLUDE
  $K evaluate --result "$2" --reference "$target" --exclude "$3,$(spike_half test)" \
    --report "${2%.glb}-validation.json" > /dev/null
  $K evaluate --result "$2" --reference "$target" --exclude "$3,$(spike_half validation)" \
    --report "${2%.glb}-test.json" > /dev/null
  printf '%-44s %-28s %s\n' "$1" "$(brief_scores "${2%.glb}-validation.json")" "$(report_scores "${2%.glb}-test.json")"
}
spikes() {
  source=$D/ict/ict_face.glb target=$D/ict/ict.glb
  local examples=jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L mirrored
  local common=(--source "$source" --target "$target" --markers scripts/markers_ict_face_to_head.txt --backend cpu --quiet)
  echo "# spikes: ICT face -> ICT full head; retarget examples $examples"
  printf '%-44s %-28s %s\n' method "validation (ref, rel. L2, drift)" \
    "test (ref, rel. L2, scaled, scale, drift, worst, >3%, mean over moving)"
  for keep in 0 0.01; do
    local corr=(--correspondence "$out/spikes-keep-$keep.corr" --keep-rest "$keep")
    $K transfer "${common[@]}" "${corr[@]}" --out "$out/spikes-transfer-keep-$keep.glb" > /dev/null
    $K retarget "${common[@]}" "${corr[@]}" --examples "$examples" --out "$out/spikes-retarget-keep-$keep.glb" \
      --report "$out/spikes-retarget-keep-$keep.json" > /dev/null
    mirrored=$(mirrored_of "$out/spikes-retarget-keep-$keep.json")
    spike_score "plain transfer, --keep-rest $keep" "$out/spikes-transfer-keep-$keep.glb" "$examples,$mirrored"
    spike_score "retarget (default), --keep-rest $keep" "$out/spikes-retarget-keep-$keep.glb" "$examples,$mirrored"
  done
  far_split "$out"/spikes-{transfer,retarget}-keep-{0,0.01}.glb -- --exclude "$examples,$mirrored,$(spike_half validation)"
  echo
}
spikes
