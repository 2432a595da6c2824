#!/usr/bin/env bash
# three.js check (CTest ThreeJs.LoadsMorphTargetsNormalsAndPlacement): keysmith
# retargets the bundled example onto a target placed as in a scene (scaled to
# metres, lifted by 1.6), and three.js's GLTFLoader (tests/threejs/check.mjs,
# headless in Node.js) must find every morph target by name, the normals and
# morph normals, and the object where the target was; --no-normals output has
# none. Exit 77 (skipped) when three is not installed (scripts/setup.sh
# installs it), except under CI.
#   bash tests/threejs/run.sh build/tools/keysmith
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
keysmith="$1"
example="$here/../../examples/ict_face"
if [ ! -f "$here/node_modules/three/package.json" ] || ! command -v node > /dev/null; then
  echo "three.js is not installed (npm install in tests/threejs)"
  [ -n "${CI:-}" ] && exit 1 || exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Source and target placed by their nodes, as an artist's scene places them
# (without markers the two share a frame).
place() {
  /usr/bin/python3 -c "
import json, sys; sys.path.insert(0, '$here/../blender'); from glb_files import with_node
with_node(sys.argv[1], sys.argv[2], json.loads(sys.argv[3]))" "$@"
}
place "$example/source.glb" "$work/placed_source.glb" '{"scale": [0.01, 0.01, 0.01], "translation": [0, 1.6, 0]}'
place "$example/target.glb" "$work/placed_target.glb" \
  '{"name": "Head", "scale": [0.01, 0.01, 0.01], "translation": [0, 1.6, 0]}'
shapes=jawOpen,eyeBlink_L,mouthSmile_L,browInnerUp_L
"$keysmith" retarget --source "$example/source.glb" --target "$example/target.glb" --only $shapes \
  --out "$work/retarget.glb" --quiet
"$keysmith" retarget --source "$example/source.glb" --target "$example/target.glb" --only $shapes \
  --out "$work/flat.glb" --quiet --no-normals
"$keysmith" retarget --source "$work/placed_source.glb" --target "$work/placed_target.glb" --only $shapes \
  --out "$work/placed_out.glb" --quiet
cd "$here"
# Output order is the source's (source.glb: jawOpen, eyeBlink_L, mouthSmile_L, ...).
order=$(/usr/bin/python3 -c "
import sys; sys.path.insert(0, '$here/../blender'); from glb_files import read_shapes
print(','.join(read_shapes('$work/retarget.glb')[1]))")
status=0
node check.mjs "$work/retarget.glb" "$order" || status=1
node check.mjs "$work/flat.glb" "$order" --no-normals || status=1
placed=$(node check.mjs "$work/placed_out.glb" "$order") || status=1
echo "$placed"
/usr/bin/python3 -c "
import json, sys
r = json.loads(sys.argv[1])
ok = r['mesh'] == 'Head' and abs(r['world_position'][1] - 1.6) < 1e-9 and all(abs(s - 0.01) < 1e-9 for s in r['world_scale'])
print('placement kept' if ok else 'FAIL: the object is not where the target was: %s' % r)
sys.exit(0 if ok else 1)" "$placed" || status=1
exit $status
