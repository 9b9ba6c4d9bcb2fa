"""Is a fitted plane sound enough to report as a success? A welding cell acts on the plane, so a
fit is refused when its own numbers say it is not a plate seen well by the sweep. Pure Python +
numpy, no rclpy.

The default bounds come from the sensor model of the paper (UBG-04LX-F01, range accuracy
+-10 mm at 800 mm, modelled as uniform in +-10 mm: sigma_r = 10 / sqrt(3) = 5.77 mm):

* ``max_rms`` 12 mm (about 2 sigma_r): the rms orthogonal residual of a plane fitted to one
  plate is at most sigma_r (residual = range error x cos(incidence)); measured 4.9-5.6 mm for
  theta_p = 0-30 deg. Twice that means the points are not one plane (a second surface, a
  corrupted scan, a wrong mounting).
* ``min_eigen_ratio`` 25 (lambda_2 / lambda_1): the in-plane spread across the sweep's thinnest
  direction must clearly exceed its thickness, or the normal is poorly defined. A plate gives
  hundreds (the 180 deg two-scan sweep: lambda_2 ~ d^2 = 0.013 m^2 against sigma_r^2 = 3.3e-5
  m^2, ratio ~400; d = 68.7 mm: ~140); noisy collinear points give ~1.
* ``min_scans`` 2 scans with at least ``min_scan_points`` 10 points each: one scan is one line.
* ``min_valid_fraction`` 0.5: at least half of the beams the sweep aimed into the scan fan gave a
  range in the fit (the plate fills the fan; fewer means it was missed, occluded or the scans were
  damaged).
* ``min_inlier_fraction`` 0.5: a robust method kept at least half of the points.
* ``min_rms`` 0.5 mm: the rms residual is not below the sensor's noise floor (a tenth of
  sigma_r). Real ranges are noisy: a sweep that fits to 0.0 mm is not from the sensor (a second
  publisher sending synthetic scans gave exactly that).
* ``max_dropped_fraction`` 0.2: at most a fifth of the goal's scans and of its joint states were
  dropped as implausible or malformed; a sweep built on more is not vouched for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class SoundnessRules:
    max_rms: float = 0.012
    min_points: int = 30
    min_scans: int = 2
    min_scan_points: int = 10
    min_valid_fraction: float = 0.5
    min_eigen_ratio: float = 25.0
    min_inlier_fraction: float = 0.5
    min_rms: float = 0.0005
    max_dropped_fraction: float = 0.2

    @classmethod
    def of(cls, values) -> "SoundnessRules":
        """The rules from any object with attributes of these names (the detector's
        parameters, hlrf_bag detect: both from detector_config)."""
        return cls(**{f.name: getattr(values, f.name) for f in fields(cls)})


@dataclass
class SoundnessReport:
    problems: list
    scans_contributing: int
    valid_fraction: float
    eigen_ratio: float

    @property
    def sound(self) -> bool:
        return not self.problems

    def text(self) -> str:
        return "; ".join(self.problems) if self.problems else "sound"


def points_per_scan(scan_index, num_scans: int) -> np.ndarray:
    """Points each scan contributed (``scan_index`` of every point)."""
    return np.bincount(np.asarray(scan_index, dtype=np.int64), minlength=num_scans)


def input_problems(dropped: dict | None, rules: SoundnessRules) -> list:
    """What the goal's inputs lost: more than max_dropped_fraction of a stream dropped."""
    out = []
    for what, (n_drop, n_all) in (dropped or {}).items():
        if n_all > 0 and n_drop / n_all > rules.max_dropped_fraction:
            out.append(
                f"{n_drop} of {n_all} {what} dropped ({n_drop / n_all:.0%}; "
                f"max_dropped_fraction {rules.max_dropped_fraction:.0%})"
            )
    return out


def rms_problems(rms: float, rules: SoundnessRules, what: str = "") -> list:
    """An rms residual above max_rms (not one plane) or below min_rms (not the sensor)."""
    out = []
    if not (math.isfinite(rms) and rms <= rules.max_rms):
        out.append(
            f"{what}rms residual {rms * 1000:.1f} mm above max_rms "
            f"{rules.max_rms * 1000:.1f} mm (the points are not one plane)"
        )
    if math.isfinite(rms) and rms < rules.min_rms:
        out.append(
            f"{what}rms residual {rms * 1000:.3f} mm below min_rms "
            f"{rules.min_rms * 1000:.2f} mm, the sensor's noise floor (ranges this exact are "
            "not from the sensor)"
        )
    return out


def check_seam(est, rules: SoundnessRules = SoundnessRules(), dropped=None) -> list:
    """The problems of a seam.SeamEstimate: its inputs' drops and each plate's rms."""
    problems = input_problems(dropped, rules)
    for i, pl in enumerate(est.planes):
        problems += rms_problems(pl.rms, rules, f"plate {i + 1}: ")
    if not np.all(np.isfinite(est.covariance)):
        problems.append("the seam's covariance is not finite")
    return problems


def check_plane(
    est,
    scan_index,
    num_scans: int,
    beams_aimed: int,
    rules: SoundnessRules = SoundnessRules(),
    dropped: dict | None = None,
) -> SoundnessReport:
    """Checks a PlaneEstimate against the rules. ``scan_index``: the scan of each point given to
    the fit; ``num_scans``: scans in the sweep; ``beams_aimed``: beams the sweep aimed into the
    fan (scans x beams per fan); ``dropped``: ``{"scans": (dropped, received), ...}`` of the
    goal's input streams."""
    problems = []
    n = int(est.num_points)
    per_scan = points_per_scan(scan_index, num_scans)
    contributing = int(np.count_nonzero(per_scan >= rules.min_scan_points))
    valid = n / beams_aimed if beams_aimed > 0 else 0.0
    ev = np.asarray(est.eigenvalues, dtype=float)
    l1, l2 = (float(ev[0]), float(ev[1])) if ev.size == 3 else (math.nan, math.nan)
    ratio = l2 / l1 if l1 > 0 else (math.inf if l2 > 0 else math.nan)
    if not np.all(np.isfinite(np.asarray(est.normal, dtype=float))):
        problems.append("the normal is not finite")
    if n < rules.min_points:
        problems.append(f"only {n} points (min_points {rules.min_points})")
    if contributing < rules.min_scans:
        problems.append(
            f"only {contributing} of {num_scans} scans gave at least "
            f"{rules.min_scan_points} points (min_scans {rules.min_scans})"
        )
    if valid < rules.min_valid_fraction:
        problems.append(
            f"only {valid:.0%} of the {beams_aimed} beams aimed at the plate gave a "
            f"range (min_valid_fraction {rules.min_valid_fraction:.0%})"
        )
    problems += rms_problems(est.rms_residual, rules)
    problems += input_problems(dropped, rules)
    if not (ratio >= rules.min_eigen_ratio):
        problems.append(
            f"eigenvalue ratio lambda2/lambda1 {ratio:.3g} below min_eigen_ratio "
            f"{rules.min_eigen_ratio:g} (the normal is poorly defined)"
        )
    if n > 0 and est.num_inliers / n < rules.min_inlier_fraction:
        problems.append(
            f"the fit kept only {est.num_inliers} of {n} points as inliers "
            f"(min_inlier_fraction {rules.min_inlier_fraction:.0%})"
        )
    return SoundnessReport(problems, contributing, valid, ratio)
