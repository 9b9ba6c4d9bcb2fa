"""hlrf_plan --quick: wall time of the whole command (a fresh process: imports, the Monte Carlo
of every default candidate, the verdict), three runs, for the issue-21 target of 30 s on the
2-core machine; and the full (1000-trial) run once, for scale.

Run: make bench BENCH=plan   (or scripts/run.sh python bench/bench_plan.py)
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MET, NOT_MET, exit_status, print_table, target  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "install/hlrf_bringup/lib/hlrf_bringup/hlrf_plan"
CASES = [
    ("prototype, ET 1.5°, Em 3°", ["--et", "1.5", "--em", "3", "--sensor", "prototype"]),
    ("paper, ET 0.04°, Em 3°", ["--et", "0.04", "--em", "3", "--sensor", "paper"]),
]


def run(args) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([str(PLAN), *args, "--no-progress"], capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        raise SystemExit(f"hlrf_plan {' '.join(args)} failed: {r.stderr}")
    return dt


def main() -> int:
    rows, worst = [], 0.0
    for name, args in CASES:
        quick = [run([*args, "--quick"]) for _ in range(3)]
        full = run(args)
        worst = max(worst, max(quick))
        rows.append([name, f"{min(quick):.1f}", f"{sorted(quick)[1]:.1f}", f"{max(quick):.1f}",
                     f"{full:.1f}"])  # fmt: skip
    print_table(
        "hlrf_plan wall time [s] (whole process; default candidates)",
        ["case", "quick min", "quick median", "quick max", "full (1000 trials)"],
        rows,
    )
    target("plan", f"hlrf_plan --quick under 30 s (slowest of 6 runs: {worst:.1f} s)",
           MET if worst < 30.0 else NOT_MET)  # fmt: skip
    return exit_status("plan")


if __name__ == "__main__":
    sys.exit(main())
