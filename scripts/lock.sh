#!/usr/bin/env bash
# Regenerates requirements.lock from requirements.in in a throwaway Python 3.11 venv.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
"${HLRF_PYTHON:-python3.11}" -m venv "$TMP/venv"
"$TMP/venv/bin/python" -m pip install --quiet -r "$ROOT/requirements.in"
{ echo "# Full pinned environment for .venv, generated from requirements.in by 'make lock'. Do not edit by hand."
  "$TMP/venv/bin/python" "$ROOT/scripts/freeze.py"; } > "$ROOT/requirements.lock"
echo "wrote requirements.lock"
