"""Sweep planning and assembly for the plane detector: which wrist angles to visit, which beams
of each LaserScan to keep, and the stacked sweep in {W}. Pure numpy, no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hlrf_geometry.geometry import GeometryError, Mounting, Sweep, scans_to_sweep


class SweepError(GeometryError):
    """A sweep request or a scan that cannot be used (bad angles, wrong beam layout, too few
    beams)."""


# The last stop of a sweep is kept when it lands within this of wrist_end (rad, 0.057 deg): a
# step typed as 0.5236 for 30 deg overshoots 300 deg by 2e-5 rad after ten steps. Far below the
# settle tolerance (0.2 deg), so the stop is clamped onto wrist_end, never beyond it.
END_TOLERANCE = 1e-3


def plan_wrist_angles(
    start: float,
    end: float,
    step: float,
    lower: float = -math.inf,
    upper: float = math.inf,
    end_tolerance: float = END_TOLERANCE,
) -> np.ndarray:
    """Wrist stops ``start, start + step, ...`` up to and including ``end`` (rad).

    A stop that lands within ``end_tolerance`` beyond ``end`` is kept and clamped onto ``end``.
    Stops outside ``[lower, upper]`` are an error naming the limit, not silently dropped.
    """
    for name, v in (("wrist_start", start), ("wrist_end", end), ("wrist_step", step)):
        if not math.isfinite(v):
            raise SweepError(f"{name} must be finite, got {v}")
    if step <= 0.0:
        raise SweepError(f"wrist_step must be > 0 rad, got {step}")
    if end < start:
        raise SweepError(
            f"wrist_end ({math.degrees(end):.2f} deg) is before wrist_start "
            f"({math.degrees(start):.2f} deg)"
        )
    if start < lower - 1e-9 or end > upper + 1e-9:
        raise SweepError(
            f"sweep {math.degrees(start):.1f}..{math.degrees(end):.1f} deg leaves the wrist "
            "limits "
            f"{math.degrees(lower):.1f}..{math.degrees(upper):.1f} deg"
        )
    m = int(math.floor((end - start + end_tolerance) / step)) + 1
    angles = start + step * np.arange(m)
    angles[-1] = min(angles[-1], end)
    return angles


def central_beams(
    num_ranges: int,
    angle_min: float,
    angle_increment: float,
    scan_angle: float,
    center: float = 0.0,
) -> np.ndarray:
    """Indices of the k = round(scan_angle / angle_increment) beams nearest ``center`` (the LRF's
    central axis), in scan order: the paper's crop of the 240 deg scan to theta_s."""
    if not (math.isfinite(angle_increment) and angle_increment > 0.0):
        raise SweepError(f"scan angle_increment must be > 0, got {angle_increment}")
    if not (math.isfinite(scan_angle) and scan_angle > 0.0):
        raise SweepError(f"scan_angle must be > 0 rad, got {scan_angle}")
    k = int(round(scan_angle / angle_increment))
    if k < 2:
        raise SweepError(
            f"scan_angle {math.degrees(scan_angle):.2f} deg keeps fewer than 2 beams "
            f"at {math.degrees(angle_increment):.3f} deg"
        )
    angles = angle_min + angle_increment * np.arange(num_ranges)
    if k > num_ranges:
        raise SweepError(
            f"scan_angle {math.degrees(scan_angle):.1f} deg needs {k} beams, "
            f"the scan has {num_ranges}"
        )
    # The window of k consecutive beams whose centre is nearest to `center`.
    first = int(round((center - angle_min) / angle_increment - (k - 1) / 2.0))
    if first < 0 or first + k > num_ranges:
        raise SweepError(
            f"the {math.degrees(scan_angle):.1f} deg window around "
            f"{math.degrees(center):.1f} deg is outside the scan "
            f"({math.degrees(angle_min):.1f}..{math.degrees(angles[-1]):.1f} deg)"
        )
    return np.arange(first, first + k)


@dataclass
class SweepAssembler:
    """Collects cropped scans, one per wrist stop, and turns them into one Sweep in {W}."""

    mounting: Mounting = field(default_factory=Mounting)
    scan_angle: float = math.radians(40.0)
    range_min: float = 0.0
    range_max: float = math.inf
    _ranges: list = field(default_factory=list, init=False, repr=False)
    _angles: list = field(default_factory=list, init=False, repr=False)
    _wrist: list = field(default_factory=list, init=False, repr=False)

    def add_scan(
        self,
        ranges,
        angle_min: float,
        angle_increment: float,
        wrist_angle: float,
        range_min: float | None = None,
        range_max: float | None = None,
    ) -> int:
        """Crops one LaserScan to the scan angle and stores it with the wrist angle it was taken
        at. Returns the number of usable (finite, in-range) beams it contributed."""
        r = np.asarray(ranges, dtype=float)
        if r.ndim != 1 or r.size == 0:
            raise SweepError(f"a scan must be a non-empty 1-D range array, got shape {r.shape}")
        if not math.isfinite(wrist_angle):
            raise SweepError(f"wrist angle must be finite, got {wrist_angle}")
        idx = central_beams(r.size, angle_min, angle_increment, self.scan_angle)
        if self._angles and len(idx) != len(self._angles[0]):
            raise SweepError(
                f"scan keeps {len(idx)} beams, earlier scans kept {len(self._angles[0])}"
            )
        lo = self.range_min if range_min is None else max(self.range_min, range_min)
        hi = self.range_max if range_max is None else min(self.range_max, range_max)
        rk = r[idx]
        rk = np.where((rk >= lo) & (rk <= hi), rk, np.nan)
        self._ranges.append(rk)
        self._angles.append(angle_min + angle_increment * idx)
        self._wrist.append(float(wrist_angle))
        return int(np.count_nonzero(np.isfinite(rk)))

    def __len__(self) -> int:
        return len(self._wrist)

    @property
    def beams_per_scan(self) -> int:
        """Beams each scan keeps in the fan (0 before the first scan)."""
        return len(self._angles[0]) if self._angles else 0

    def sweep(self) -> Sweep:
        """All scans so far as one Sweep in {W} (invalid beams dropped)."""
        if not self._wrist:
            raise SweepError("no scans collected")
        return scans_to_sweep(
            np.vstack(self._ranges), np.vstack(self._angles), np.array(self._wrist), self.mounting
        )
