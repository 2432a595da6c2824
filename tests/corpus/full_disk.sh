#!/usr/bin/env bash
# Writes on a full disk fail with exit 2 and leave no partial file: render
# (PNG), transfer (GLB and report) into a 64 KiB tmpfs. Needs root to mount
# one; skipped (exit 77) elsewhere, except under CI, where it must run.
#   bash tests/corpus/full_disk.sh KEYSMITH KEYSMITH_RENDER SOURCE_DIR
set -uo pipefail
keysmith="$1" render="$2" src="$3"
mnt=$(mktemp -d)
if ! mount -t tmpfs -o size=64k tmpfs "$mnt" 2>/dev/null; then
  rmdir "$mnt"
  echo "cannot mount a tmpfs (not root?): skipped"
  [ -n "${CI:-}" ] && exit 1
  exit 77
fi
trap 'umount "$mnt"; rmdir "$mnt"' EXIT
status=0
check() {  # check NAME EXPECTED_EXIT ACTUAL_EXIT
  if [ "$2" != "$3" ]; then echo "FAIL $1: exit $3, expected $2"; status=1; else echo "ok   $1"; fi
}
"$render" render "$src/examples/ict_face/target.glb" --out "$mnt/r" --size 256x256 --views front > /dev/null 2>&1
check "render on a full disk" 2 $?
for f in "$mnt"/r/*; do
  [ -s "$f" ] || { echo "FAIL render left an empty file: $f"; status=1; }
done
rm -rf "$mnt/r"
"$keysmith" transfer --source "$src/examples/ict_face/source.glb" --target "$src/examples/ict_face/target.glb" \
  --out "$mnt/out.glb" --quiet --backend cpu > /dev/null 2>&1
check "transfer on a full disk" 2 $?
left=$(ls -A "$mnt")
[ -z "$left" ] || { echo "FAIL transfer left: $left"; status=1; }
exit $status
