#!/usr/bin/env bash
# Every kind of JSON report keysmith writes, in its variants (retarget with
# one and with automatic regions, transfer, a shard, a resumed run, a batch
# with a failed job, evaluate with a baseline, training shapes, regions and
# contact gaps, suggest), validated against docs/schemas/ with Debian's
# python3-jsonschema (tests/validate_reports.py). The Python module's test
# validates the report it returns the same way.
#   bash tests/reports/check_reports.sh KEYSMITH_BINARY SCRATCH
set -euo pipefail
K=$1
out=$2
root="$(cd "$(dirname "$0")/../.." && pwd)"
E="$root/examples/ict_face"
V="/usr/bin/python3 $root/tests/validate_reports.py"
rm -rf "$out" && mkdir -p "$out" && cd "$out"

$K retarget -q --source "$E/source.glb" --target "$E/target.glb" --out r.glb --report retarget.json
$K retarget -q --source "$E/source.glb" --target "$E/target.glb" --regions auto --region-count 4 --out a.glb \
  --report retarget-auto.json
$K transfer -q --source "$E/source.glb" --target "$E/target.glb" --out t.glb --report transfer.json
$K retarget -q --source "$E/source.glb" --target "$E/target.glb" --shard 1/2 --out s.glb --report shard.json
$K retarget -q --source "$E/source.glb" --target "$E/target.glb" --resume --out r2.glb --report resumed.json
$V job retarget.json retarget-auto.json transfer.json shard.json resumed.json

cat > jobs.json <<JOBS
{"jobs": [{"command": "retarget", "source": "$E/source.glb", "target": "$E/target.glb", "out": "b1.glb"},
          {"command": "transfer", "source": "$E/source.glb", "target": "missing.glb", "out": "b2.glb"}]}
JOBS
code=0
$K batch jobs.json -q --report batch.json 2> /dev/null || code=$?
[ "$code" = 4 ] || { echo "batch with a failed job: exit $code, expected 4"; exit 1; }
$V batch batch.json

$K regions --target "$E/target.glb" --count 4 --out regions.txt > /dev/null
$K evaluate --result r.glb --reference "$E/reference.glb" --baseline t.glb --training "$E/target.glb" \
  --regions regions.txt --report evaluate.json > /dev/null
$K evaluate --result r.glb --reference "$E/reference.glb" --report evaluate-plain.json > /dev/null
$V evaluate evaluate.json evaluate-plain.json
/usr/bin/python3 - evaluate.json <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
# the variants the schema must cover are really there
assert "baseline" in r and "regions" in r["result"], "evaluate report lacks its baseline or regions"
assert any("contact" in s for s in r["result"]["shapes"]), "no contact gap measured"
PY

$K suggest --source "$E/source.glb" --report suggest.json > /dev/null
$K suggest --source "$E/source.glb" --have jawOpen,eyeBlink_L --report suggest-have.json > /dev/null
$V suggest suggest.json suggest-have.json
echo "every report conforms to its schema"
