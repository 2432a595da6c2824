#!/usr/bin/env bash
# Checks that #include "..." lines only run downwards through the layers
# (README, "Architecture"): each folder may include itself and the folders
# listed for it, nothing else. Prints every offending line; exits 1 if any.
#   bash tests/layering_check.sh [REPO_ROOT]
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"

# folder -> the folders its files may include (besides their own).
# include/keysmith (the public headers, which include only each other and
# Eigen) is below them all: the library's errors are the public ones.
declare -A allowed=(
  [include/keysmith]="keysmith"
  [compute]="keysmith compute shaders"
  [host/core]="keysmith compute host/core"
  [host/io]="keysmith compute host/core"
  [host/method]="keysmith compute host/core host/io"
  [host/analysis]="keysmith compute host/core host/io host/method"
  [host/batch]="keysmith compute host/core host/io host/method host/analysis"
  [host/api]="keysmith compute host/core host/io host/method host/analysis host/batch"
  [host/render]="keysmith compute host/core host/io"
)

status=0
for layer in include/keysmith compute host/core host/io host/method host/analysis host/batch host/api host/render; do
  while IFS= read -r hit; do
    file=${hit%%:*}
    included=$(sed -E 's/.*#include "([^"]+)".*/\1/' <<< "${hit#*:*:}")
    # Generated headers of the build tree (keysmith_spirv.h) have no folder.
    [[ $included == */* ]] || continue
    ok=0
    [[ $included == "$layer"/* || ( $layer == include/keysmith && $included == keysmith/* ) ]] && ok=1
    for dir in ${allowed[$layer]}; do
      [[ $included == "$dir"/* ]] && ok=1
    done
    if [ $ok -eq 0 ]; then
      echo "$file includes $included: $layer may include only ${allowed[$layer]}"
      status=1
    fi
  done < <(grep -rn '^#include "' "$layer" --include='*.h' --include='*.cpp' || true)
done
[ $status -eq 0 ] && echo "includes run downwards"
exit $status
