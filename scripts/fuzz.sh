#!/usr/bin/env bash
# Runs each libFuzzer harness of tests/fuzz (glTF/GLB, OBJ folders, the text
# readers: markers, region labels, pairs, correspondence files) for SECONDS
# (default 60), from seeds made of the bad-input corpus's files and, where
# data/ is there (or $KEYSMITH_DATA), the real marker and pairs files.
#   bash scripts/sanitize.sh               # builds build-sanitize/, runs this for 20 s each
#   FUZZ_BUILD=build-sanitize bash scripts/fuzz.sh 3600    # a longer run: an hour each
# A crash, sanitizer report, leak, timeout (10 s) or input over 2 GiB stops
# that fuzzer and fails the run; the input that did it is saved as
# FUZZ_BUILD/fuzz/<harness>/crash-* (or leak-*, timeout-*, oom-*): add it
# to tests/corpus/make_corpus.py as a case once fixed. Inputs that found new
# code paths accumulate in FUZZ_BUILD/fuzz/<harness>/found/ across runs.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
build="${FUZZ_BUILD:-build-sanitize}"
root="$build/fuzz"
[ -x "$build/tests/fuzz/fuzz_gltf" ] || { echo "no fuzzers in $build: run scripts/sanitize.sh first" >&2; exit 2; }

# Seeds: the corpus's files (valid and broken), as each harness takes them.
[ -f "$build/corpus/cases.json" ] || python3 tests/corpus/make_corpus.py --keysmith "$build/tools/keysmith" "$build/corpus" > /dev/null
corpus="$build/corpus"
for h in gltf obj text; do rm -rf "$root/$h/seeds"; mkdir -p "$root/$h/seeds" "$root/$h/found"; done
find "$corpus" -maxdepth 1 -type f \( -name '*.glb' -o -name '*.gltf' \) -size -64k -exec cp {} "$root/gltf/seeds/" \;
i=0
for folder in "$corpus"/obj_*/ "$corpus"/obj_source/; do
  neutral="$folder/Neutral.obj"
  [ -f "$neutral" ] || continue
  shape=$(find "$folder" -maxdepth 1 -type f -name '*.obj' ! -name Neutral.obj | head -n 1)
  { cat "$neutral"; if [ -n "$shape" ]; then printf '\0'; cat "$shape"; fi; } > "$root/obj/seeds/$i.bin"
  i=$((i + 1))
done
seed_text() {  # seed_text READER_BYTE FILE
  [ -f "$2" ] || return 0
  { printf "\\x$(printf %02x "$1")"; head -c 65536 "$2"; } > "$root/text/seeds/$1-$(basename "$2")"
}
for f in "$corpus"/markers*.txt "${KEYSMITH_DATA:-data}"/markers_*.txt; do seed_text 0 "$f"; done
for f in "$corpus"/regions*.txt; do seed_text 1 "$f"; done
for f in "$corpus"/pairs*.txt "${KEYSMITH_DATA:-data}"/pairs_*.tsv; do seed_text 2 "$f"; done
for f in "$corpus"/*correspondence*.txt; do seed_text 3 "$f"; done

status=0
for h in gltf obj text; do
  echo "== fuzz_$h for $seconds s ($(ls "$root/$h/seeds" | wc -l) seeds)"
  if ! "$build/tests/fuzz/fuzz_$h" -max_total_time="$seconds" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$root/$h/" "$root/$h/found" "$root/$h/seeds" \
      > "$root/$h/log.txt" 2>&1; then
    echo "FAIL fuzz_$h: see $root/$h/log.txt"; tail -n 30 "$root/$h/log.txt"; status=1
  else
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$root/$h/log.txt" | sed 's/^/   /'
  fi
done
exit $status
