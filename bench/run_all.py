"""Runs every benchmark in bench/ (files named bench_*.py) and prints their tables."""

import runpy
import sys
from pathlib import Path

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here))
only = sys.argv[1:]
failed = []
for path in sorted(here.glob("bench_*.py")):
    if only and not any(o in path.stem for o in only):
        continue
    print(f"\n===== {path.name} =====", flush=True)
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as e:
        if e.code not in (0, None):
            failed.append(path.name)
    except Exception as e:  # one broken benchmark must not hide the others' tables
        import traceback

        traceback.print_exc()
        failed.append(f"{path.name} ({type(e).__name__}: {e})")
if failed:
    sys.exit(f"benchmarks failed: {failed}")
