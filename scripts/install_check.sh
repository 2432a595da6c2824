#!/usr/bin/env bash
# What a user of the installed package gets, from a build folder:
#   1. `cmake --install` into a temporary prefix; the installed keysmith,
#      run from another folder, writes the build tree's bytes and finds
#      keysmith-render;
#   2. a consumer project (tests/consumer) configured against the prefix with
#      find_package(keysmith CONFIG) builds, links keysmith::keysmith and
#      retargets the bundled example to the same bytes;
#   3. the installed Python module imports (PYTHONPATH at it) and retargets
#      to the same bytes; with the characters of data/ (or
#      $KEYSMITH_DATA), its MakeHuman -> ICT face retarget is the command
#      line's within 1e-6 of the diagonal;
#   4. the Debian package (CPack) builds, and its contents, unpacked, run.
#   bash scripts/install_check.sh [BUILD_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
E="$root/examples/ict_face"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix="$tmp/prefix"

cmake --install "$build" --prefix "$prefix" > "$tmp/install.log"
mkdir "$tmp/elsewhere" && cd "$tmp/elsewhere"
"$build/tools/keysmith" retarget -q --source "$E/source.glb" --target "$E/target.glb" --out built.glb
"$prefix/bin/keysmith" retarget -q --source "$E/source.glb" --target "$E/target.glb" --out installed.glb
cmp built.glb installed.glb
echo "installed keysmith: the build tree's bytes"
"$prefix/bin/keysmith" render installed.glb --out renders --shapes jawOpen > /dev/null
ls renders/jawOpen*.png > /dev/null && echo "installed keysmith runs the installed keysmith-render"

cmake -S "$root/tests/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
  > "$tmp/consumer.log"
cmake --build "$tmp/consumer" >> "$tmp/consumer.log"
"$tmp/consumer/consumer" "$E/source.glb" "$E/target.glb" consumer.glb
cmp built.glb consumer.glb
echo "find_package(keysmith CONFIG) consumer: the same bytes"

py="$(find "$prefix" -name 'keysmith*.so' -path '*dist-packages*' -printf '%h\n' | head -n 1)"
PYTHONPATH="$py" /usr/bin/python3 -c "
import keysmith, sys
keysmith.retarget('$E/source.glb', '$E/target.glb').save('python.glb')
print('installed Python module', keysmith.__version__, 'from', keysmith.__file__)"
cmp built.glb python.glb
echo "installed Python module: the same bytes"
D="${KEYSMITH_DATA:-$root/data}"
if [ -f "$D/makehuman/makehuman_head.glb" ]; then
  pair=(--source "$D/makehuman/makehuman_head.glb" --target "$D/ict/ict_face.glb"
        --markers "$D/markers_makehuman_head_to_ict_face.txt" --pairs "$D/pairs_makehuman_head_to_ict.tsv")
  "$prefix/bin/keysmith" retarget -q "${pair[@]}" --out mh_ict_cli.glb
  PYTHONPATH="$py" /usr/bin/python3 - "$D" <<'PY'
import sys
import numpy as np
import keysmith
d = sys.argv[1]
res = keysmith.retarget(d + "/makehuman/makehuman_head.glb", d + "/ict/ict_face.glb",
                        markers=d + "/markers_makehuman_head_to_ict_face.txt",
                        pairs=d + "/pairs_makehuman_head_to_ict.tsv")
cli = keysmith.load("mh_ict_cli.glb")
assert res.names == cli.names, "the module's shapes are not the command line's"
diagonal = np.linalg.norm(cli.vertices.max(axis=0) - cli.vertices.min(axis=0))
gap = np.abs(res.deltas - cli.deltas).max() / diagonal
print("installed Python module, MakeHuman -> ICT face: %d shapes, largest gap %.2e of the diagonal" % (len(res.names), gap))
assert gap < 1e-6, "the module's result is %.2e of the diagonal from the command line's" % gap
PY
else
  echo "no characters at $D (data/ or \$KEYSMITH_DATA)"; exit 1
fi

(cd "$build" && cpack -G DEB -B "$tmp/deb" > "$tmp/cpack.log")
deb=$(ls "$tmp"/deb/*.deb)
dpkg-deb --info "$deb" | grep -E "Package|Version|Depends" | sed 's/^ */  /'
dpkg-deb -x "$deb" "$tmp/unpacked"
"$tmp/unpacked/usr/bin/keysmith" retarget -q --source "$E/source.glb" --target "$E/target.glb" --out deb.glb
cmp built.glb deb.glb
PYTHONPATH="$tmp/unpacked/usr/lib/python3/dist-packages" /usr/bin/python3 -c "import keysmith; print('deb Python module', keysmith.__version__)"
test -f "$tmp/unpacked/usr/share/keysmith/keysmith_blender.zip"
test -f "$tmp/unpacked/usr/lib/cmake/keysmith/keysmithConfig.cmake"
echo "$(basename "$deb"): builds, and its keysmith, module, add-on and CMake package are there and run"
