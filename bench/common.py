"""Shared helpers of the benchmarks: timing, intervals, table printing and target verdicts.

A target's verdict is one of MET, NOT_MET or TIE ("tie within noise": the 95 % interval of the
measured quantity contains the target's boundary). :func:`target` prints it and records it in
RESULTS, which bench/run_all.py reads to say which benchmark missed which target; a benchmark
returns :func:`exit_status` (1 when one of its targets is not met).
"""

from __future__ import annotations

import gc
import math
import os
import sys
import sysconfig
import time
from pathlib import Path

import numpy as np

MET, NOT_MET, TIE = "met", "not met", "tie within noise"
RESULTS: list[tuple[str, str, str]] = []  # (benchmark, verdict, target text), in run order
# Benchmark-only peers (Open3D, pyransac3d): installed here by `make bench-deps`.
BENCH_PREFIX = Path(__file__).resolve().parent.parent / ".venv" / "bench"


def add_bench_site() -> None:
    """Puts .venv/bench's site-packages at the end of sys.path (the project venv wins)."""
    site = sysconfig.get_path(
        "purelib", vars={"base": str(BENCH_PREFIX), "platbase": str(BENCH_PREFIX)}
    )
    if os.path.isdir(site) and site not in sys.path:
        sys.path.append(site)


def call_times(fn, repeat: int = 2000, warmup: int = 50) -> np.ndarray:
    """Wall time of each of ``repeat`` calls of fn() (s), after ``warmup`` calls, GC off."""
    for _ in range(warmup):
        fn()
    gc_was = gc.isenabled()
    gc.disable()
    try:
        ts = np.empty(repeat)
        for i in range(repeat):
            t0 = time.perf_counter()
            fn()
            ts[i] = time.perf_counter() - t0
    finally:
        if gc_was:
            gc.enable()
    return ts


def median_time(fn, repeat: int = 2000, warmup: int = 50) -> float:
    """Median wall time of one call of fn(), in seconds, over `repeat` calls (GC off)."""
    return float(np.median(call_times(fn, repeat, warmup)))


def median_ci(x, level: float = 0.95) -> tuple[float, float, float]:
    """The median of ``x`` and its distribution-free interval (order statistics: the ranks
    n/2 -+ z sqrt(n)/2 of the binomial(n, 1/2) count below the median). For call times this
    assumes independent calls; a load burst makes consecutive calls alike, so read it as a
    lower bound on the uncertainty."""
    s = np.sort(np.asarray(x, dtype=float).ravel())
    n = s.size
    z = _z(level)
    lo = max(int(math.floor(n / 2 - z * math.sqrt(n) / 2)), 0)
    hi = min(int(math.ceil(n / 2 + z * math.sqrt(n) / 2)), n - 1)
    return float(np.median(s)), float(s[lo]), float(s[hi])


def _z(level: float) -> float:
    from statistics import NormalDist

    return NormalDist().inv_cdf(0.5 + level / 2)


def limit_verdict(ci: tuple[float, float, float], limit: float) -> str:
    """``value <= limit`` decided on the interval (value, lo, hi)."""
    _, lo, hi = ci
    if hi <= limit:
        return MET
    if lo > limit:
        return NOT_MET
    return TIE


def target(bench: str, text: str, verdict: str) -> str:
    """Prints and records one target's verdict."""
    RESULTS.append((bench, verdict, text))
    print(f"  {verdict:<16}  {text}", flush=True)
    return verdict


def exit_status(bench: str) -> int:
    """1 if a target of ``bench`` was not met, else 0."""
    return int(any(b == bench and v == NOT_MET for b, v, _ in RESULTS))


def print_table(title: str, header: list[str], rows: list[list]) -> None:
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for r in cells:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
