#!/usr/bin/env bash
# Set-up, build and the whole test suite. This is the README's test command,
# and .ci/run calls exactly it.
#   bash scripts/test.sh
# The Vulkan tests run on Mesa's lavapipe (a CPU Vulkan driver) unless
# VK_ICD_FILENAMES already points elsewhere. Under CI (CI=true) a skipped
# Vulkan test is a failure, so CI proves the GPU path on every run.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
lavapipe=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
export VK_ICD_FILENAMES="${VK_ICD_FILENAMES:-$lavapipe}"
if [ -n "${CI:-}" ]; then export KEYSMITH_REQUIRE_VULKAN=1; fi
# Every tier but the studies (tests/CMakeLists.txt: fast, slow, real-data,
# vulkan, external); `ctest -L fast` alone is the minute-long check.
(cd build && ctest --output-on-failure -j"$(nproc)" --timeout 900 -LE study)
# The sanitizer tier (scripts/sanitize.sh: an ASan + UBSan build, the unit
# tests' fast tier, the bad-input corpus and the fuzzers on it): under CI
# always, elsewhere with KEYSMITH_SANITIZE=1 (it adds 10-20 minutes).
if [ -n "${CI:-}" ] || [ "${KEYSMITH_SANITIZE:-}" = 1 ]; then bash scripts/sanitize.sh; fi
