"""Validates keysmith's JSON reports against their schemas (docs/schemas/),
with Debian's python3-jsonschema:
  /usr/bin/python3 tests/validate_reports.py KIND REPORT.json...
KIND: job, batch, evaluate or suggest. Prints one line per file; exits 1 on
the first report that does not conform (naming the member and the rule)."""
import json
import os
import sys

import jsonschema

SCHEMAS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "schemas")


def validate(kind, path):
    with open(os.path.join(SCHEMAS, kind + "-report.schema.json")) as f:
        schema = json.load(f)
    with open(path) as f:
        report = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(report), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top)"
        sys.exit("%s: does not match %s-report.schema.json at %s: %s" % (path, kind, where, e.message))
    print("%s: conforms to %s-report.schema.json" % (path, kind))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    for p in sys.argv[2:]:
        validate(sys.argv[1], p)
