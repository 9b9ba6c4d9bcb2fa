#!/usr/bin/env bash
# Benchmark-only peers (Open3D, pyransac3d) into .venv/bench, constrained by the lock so that
# nothing in the project venv changes; skipped when requirements-bench.txt is unchanged.
# Open3D loads libgomp.so.1, libGL.so.1 and libX11.so.6: installed with apt when missing (as root).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PREFIX=.venv/bench
missing=()
for lib in libgomp.so.1:libgomp1 libGL.so.1:libgl1 libX11.so.6:libx11-6; do
  ldconfig -p | grep -q "${lib%%:*}" || missing+=("${lib##*:}")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "[bench-deps] installing ${missing[*]} for Open3D"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "[bench-deps] Open3D needs the Debian packages ${missing[*]}; install them (the Open3D rows will fail without)" >&2
  fi
fi
if ! cmp -s requirements-bench.txt "$PREFIX/requirements-bench.txt"; then
  scripts/run.sh python -m pip install --quiet --disable-pip-version-check --prefix "$PREFIX" \
    -c requirements.lock -r requirements-bench.txt
  cp requirements-bench.txt "$PREFIX/"
fi
