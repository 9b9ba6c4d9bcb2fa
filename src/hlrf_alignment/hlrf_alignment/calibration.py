"""θref calibration (paper Sec. 3.2, Fig. 3/5): the error curve |Eθ| + σθ over the plate angle,
from a seeded Monte Carlo of the simulated sweep, and the reference angle where it meets the
tolerable error ET. Pure numpy (no rclpy).

Three error metrics (METRICS; docs/results.md compares them on the paper's numbers):

* ``normal`` (the default): the angle between the measured and the true normal — what the tool
  alignment suffers;
* ``paper``: the paper's literal Eθ = θn − θp, θn the angle of the measured normal to z_w. θn is
  folded at 0 (a normal off by ε in any direction gives θn = ε at θp = 0, a bias of the size of
  the noise), and away from 0 an error across the tilt plane does not change θn to first order,
  so θn − θp understates what the tool alignment suffers;
* ``signed``: the signed angle of the normal in the plane of the tilt minus θp (no folding; the
  component across the tilt plane is not counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class CalibrationError(ValueError):
    """A calibration table that cannot give a reference angle (say why)."""


METRICS = ("normal", "paper", "signed")


def tilt_errors(normals, plane_normal, metric: str = "normal", tilt_axis=(1.0, 0.0, 0.0)):
    """The error (rad) of each measured normal (T, 3) against the true plate normal, in one of
    METRICS (module doc). ``tilt_axis``: the axis the plate is tilted about (x_w for the paper's
    plate); ``signed`` measures the angle about it, from z_w to the normal turned away from the
    sensor, and θp the same way. The sign of a normal does not matter."""
    from hlrf_geometry.geometry import angle_between_normals, plane_angle

    m = np.atleast_2d(np.asarray(normals, dtype=float))
    n0 = np.asarray(plane_normal, dtype=float)
    if metric == "normal":
        return angle_between_normals(m, np.broadcast_to(n0, m.shape))
    if metric == "paper":
        return plane_angle(m) - float(plane_angle(n0))
    if metric == "signed":
        a = np.asarray(tilt_axis, dtype=float)
        a = a / np.linalg.norm(a)
        z = np.array([0.0, 0.0, 1.0])

        def signed(v):
            v = np.where((v @ z < 0.0)[..., None], -v, v)  # away from the sensor: along +z_w
            return np.arctan2(np.cross(z, v) @ a, v @ z)

        return signed(m) - float(signed(n0[None])[0])
    raise CalibrationError(f"unknown error metric {metric!r}; choose one of {', '.join(METRICS)}")


@dataclass(frozen=True)
class ErrorCurve:
    """|Eθ| + σθ against θp for one method and wrist step (all in rad)."""

    method: str
    wrist_step: float
    tilts: np.ndarray
    mean_error: np.ndarray  # Eθ: mean error (in ``metric``)
    std_error: np.ndarray  # σθ: its standard deviation
    trials: int
    metric: str = "normal"

    @property
    def max_error(self) -> np.ndarray:
        return np.abs(self.mean_error) + self.std_error

    def max_error_at(self, plate_angle: float) -> float:
        """|Eθ| + σθ at a plate angle (rad), linearly interpolated; held at the ends of the
        calibrated range."""
        return float(np.interp(plate_angle, self.tilts, self.max_error))

    def reference_angle(self, tolerance: float) -> float:
        """θref: the plate angle at which |Eθ| + σθ first reaches ``tolerance`` (linear
        interpolation between the calibrated angles). Raises CalibrationError if even θp = 0
        is above the tolerance; returns the largest calibrated angle if the curve never
        reaches it (then the table, not the method, is the limit)."""
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise CalibrationError(f"tolerance must be > 0 rad, got {tolerance}")
        e = self.max_error
        if e[0] > tolerance:
            raise CalibrationError(
                f"{self.method} at Δθw = {math.degrees(self.wrist_step):g}°: the error at θp = "
                f"{math.degrees(self.tilts[0]):g}° is {math.degrees(e[0]):.4f}°, "
                f"above ET = {math.degrees(tolerance):.4f}°"
            )
        above = np.nonzero(e > tolerance)[0]
        if above.size == 0:
            return float(self.tilts[-1])
        i = int(above[0])
        t0, t1, e0, e1 = self.tilts[i - 1], self.tilts[i], e[i - 1], e[i]
        return float(t0 + (tolerance - e0) * (t1 - t0) / (e1 - e0))

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "wrist_step_deg": round(math.degrees(self.wrist_step), 9),
            "trials": int(self.trials),
            "tilts_deg": [round(math.degrees(t), 9) for t in self.tilts],
            "mean_error_deg": [float(math.degrees(v)) for v in self.mean_error],
            "std_error_deg": [float(math.degrees(v)) for v in self.std_error],
            "metric": self.metric,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "ErrorCurve":
        try:
            tilts = np.radians(np.asarray(d["tilts_deg"], dtype=float))
            mean = np.radians(np.asarray(d["mean_error_deg"], dtype=float))
            std = np.radians(np.asarray(d["std_error_deg"], dtype=float))
            curve = cls(
                str(d["method"]),
                math.radians(float(d["wrist_step_deg"])),
                tilts,
                mean,
                std,
                int(d["trials"]),
                str(d.get("metric", "normal")),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise CalibrationError(f"bad calibration entry {d!r}: {e}") from None
        if curve.metric not in METRICS:
            raise CalibrationError(
                f"calibration entry for {d.get('method')!r}: unknown metric {curve.metric!r}"
            )
        if not (
            tilts.ndim == 1
            and tilts.shape == mean.shape == std.shape
            and tilts.size >= 2
            and np.all(np.diff(tilts) > 0)
        ):
            raise CalibrationError(
                f"calibration entry for {d.get('method')!r} needs >= 2 increasing tilts "
                "with one mean and std each"
            )
        return curve


def error_curve(
    fit, sweep_fn, method: str, wrist_step: float, tilts, trials: int, seed: int = 0
) -> ErrorCurve:
    """Monte Carlo of ``trials`` sweeps per tilt: ``sweep_fn(tilt, step_deg, seed)`` -> (true
    plane, sweep), ``fit(sweep, method)`` -> estimate. Seeds are ``seed * 1_000_003 + trial`` so
    every tilt sees the same noise sequence (common random numbers)."""
    from hlrf_geometry.geometry import angle_between_normals

    tilts = np.asarray(tilts, dtype=float)
    mean, std = np.empty(len(tilts)), np.empty(len(tilts))
    for i, tilt in enumerate(tilts):
        errs = np.empty(trials)
        for k in range(trials):
            plane, sweep = sweep_fn(float(tilt), math.degrees(wrist_step), seed * 1_000_003 + k)
            errs[k] = angle_between_normals(fit(sweep, method).normal, plane.normal)
        mean[i], std[i] = errs.mean(), errs.std(ddof=1)
    return ErrorCurve(method, float(wrist_step), tilts, mean, std, int(trials))


def error_stats(errors) -> tuple[float, float]:
    """(Eθ, σθ) of a sample of errors: the mean and the Bessel-corrected standard deviation."""
    e = np.asarray(errors, dtype=float)
    return float(e.mean()), float(e.std(ddof=1))


def error_curve_batch(
    batch_fn,
    method: str,
    wrist_step: float,
    tilts,
    trials: int,
    metric: str = "normal",
    seed: int = 0,
    chunk: int = 128,
    **fit_options,
) -> ErrorCurve:
    """The Monte Carlo of error_curve, vectorised across trials: ``batch_fn(tilt, step_deg,
    trials, seed)`` -> a batch of sweeps (hlrf_sim.paper.SweepBatch: ``plane``, ``origins``,
    ``directions``, ``ranges``), fitted with estimators.fit_planes_batch (pca and range_ml
    batched, the rest trial by trial) in chunks of ``chunk`` trials; errors in ``metric``.
    Chunk i of every tilt uses seed ``[seed, i]`` (common random numbers across tilts)."""
    from hlrf_perception.estimators import fit_planes_batch

    tilts = np.asarray(tilts, dtype=float)
    mean, std = np.empty(len(tilts)), np.empty(len(tilts))
    step_deg = math.degrees(wrist_step)
    for i, tilt in enumerate(tilts):
        errs = []
        for j, start in enumerate(range(0, trials, chunk)):
            b = batch_fn(float(tilt), step_deg, min(chunk, trials - start), [seed, j])
            n, _ = fit_planes_batch(b.origins, b.directions, b.ranges, method, **fit_options)
            errs.append(tilt_errors(n, b.plane.normal, metric))
        mean[i], std[i] = error_stats(np.concatenate(errs))
    return ErrorCurve(method, float(wrist_step), tilts, mean, std, int(trials), metric)


class CalibrationTable:
    """Error curves by (method, wrist step); θref for a goal's method, step and tolerance."""

    def __init__(self, curves=()):
        self.curves = {(c.method, round(math.degrees(c.wrist_step), 6)): c for c in curves}

    def curve(self, method: str, wrist_step: float) -> ErrorCurve:
        key = (method, round(math.degrees(wrist_step), 6))
        if key not in self.curves:
            have = sorted(f"{m}@{s:g}°" for m, s in self.curves)
            raise CalibrationError(
                f"no calibration for {method} at Δθw = {math.degrees(wrist_step):g}° "
                f"(have: {', '.join(have) or 'none'})"
            )
        return self.curves[key]

    def reference_angle(self, method: str, wrist_step: float, tolerance: float) -> float:
        return self.curve(method, wrist_step).reference_angle(tolerance)

    def to_dict(self) -> dict:
        return {"curves": [c.to_dict() for c in self.curves.values()]}

    @classmethod
    def from_dict(cls, d: dict) -> "CalibrationTable":
        if not isinstance(d, dict) or not isinstance(d.get("curves"), list):
            raise CalibrationError("a calibration file holds {'curves': [...]}")
        return cls(ErrorCurve.from_dict(c) for c in d["curves"])
