#!/usr/bin/env bash
# The sanitizer tier: an AddressSanitizer + UndefinedBehaviorSanitizer build
# (clang, -O1, Eigen's and the library's assertions on) of the CLI, the unit
# tests and the libFuzzer harnesses in build-sanitize/, then
#   1. the unit tests' fast tier (the CTest label `fast`, tests/CMakeLists.txt:
#      the slow, real-data, Vulkan, render and whole-CLI tests, and the
#      peak-memory ones, are left to the release build: under the sanitizers
#      they would take most of CI's time, lavapipe is not ours, ASan's
#      quarantine holds freed memory on purpose, and the corpus runs the
#      sanitized CLI anyway),
#   2. the bad-input corpus (tests/corpus), on the sanitized CLI,
#   3. each fuzzer for FUZZ_SECONDS (default 20) from its seeds (scripts/fuzz.sh).
# A sanitizer report fails the run. Called by scripts/test.sh under CI;
#   bash scripts/sanitize.sh            (about 15 minutes on 2 cores, 10 of them the build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-sanitize
export CXX="${SANITIZE_CXX:-clang++}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Sanitize -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g1" \
  -DKEYSMITH_SANITIZE=ON -DKEYSMITH_FUZZ=ON > /dev/null
cmake --build "$build" -j"$(nproc)" --target keysmith keysmith-render keysmith_tests fuzz_gltf fuzz_obj fuzz_text

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizer_suppressions.txt:print_suppressions=0"

echo "== sanitized unit tests (fast tier)"
# The gtest filter of the `fast` label, as tests/CMakeLists.txt wrote it.
"$build/tests/keysmith_tests" --gtest_brief=1 --gtest_filter="$(cat "$build/fast_tier_filter.txt")"

echo "== sanitized bad-input corpus"
KEYSMITH_CORPUS_AS_MIB=0 KEYSMITH_CORPUS_MEMORY_SCALE=4 bash tests/corpus/run.sh "$build/tools/keysmith" "$build/corpus"

echo "== fuzzers"
FUZZ_BUILD="$build" bash scripts/fuzz.sh "${FUZZ_SECONDS:-20}"
