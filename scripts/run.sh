#!/usr/bin/env bash
# Runs a command inside the built workspace: scripts/run.sh pytest test/ ...
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$ROOT/scripts/env.sh"
cd "$ROOT"
exec "$@"
