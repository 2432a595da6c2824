#!/usr/bin/env bash
# The bad-input corpus as one test: generates it into CORPUS_DIR (a fresh
# folder) with make_corpus.py, then runs every case with run_corpus.py.
#   bash tests/corpus/run.sh KEYSMITH_BINARY CORPUS_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
keysmith="$1"
corpus="$2"
python3 "$here/make_corpus.py" --keysmith "$keysmith" "$corpus"
python3 "$here/run_corpus.py" --keysmith "$keysmith" "$corpus"
