#!/usr/bin/env bash
# Packs the Blender add-on for Edit > Preferences > Add-ons > Install...:
#   bash clients/blender/make_zip.sh [OUT.zip]   (default: build/keysmith_blender.zip)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here/../../build/keysmith_blender.zip}"
mkdir -p "$(dirname "$out")"
out="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
rm -f "$out"
(cd "$here" && /usr/bin/python3 -c "
import sys, zipfile
with zipfile.ZipFile(sys.argv[1], 'w', zipfile.ZIP_DEFLATED) as z:
    z.write('keysmith_blender/__init__.py')" "$out")
echo "$out"
