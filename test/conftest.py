"""Loads the shared fixtures; see hlrf_fixtures.py."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

pytest_plugins = ["hlrf_fixtures"]
