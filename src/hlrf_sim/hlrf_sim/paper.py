"""The paper's simulated set-up (Sec. 3.1) and its prototype (Sec. 4.1) as one call: plate, fan,
sweep, noise, and what a real hand-eye LRF adds.

Sec. 3.1: θs = 40° (114 beams at 360°/1024), d = 115 mm, plate 800 mm along z_w tilted by θp
about x_w, range noise uniform in ±10 mm along each beam, wrist stops every Δθw over a full turn
(m = 360°/Δθw). Sec. 4.1, the prototype: d = 68.7 mm, the plate's rotation axis 580 mm from
{W}, wrist stops 0..300° (m = 300°/Δθw + 1). Used by the offline demo, the benchmarks,
``calibrate``, the Monte Carlo tests and bench/reproduce.py.

The sensor measures with the true mounting (nominal + ``mounting_error_*``) and every sweep is
assembled with the nominal one, as a detector that does not know the error would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hlrf_geometry.geometry import (
    Mounting,
    PlaneModel,
    Sweep,
    beam_rays,
    scans_to_sweep,
    wrist_angles,
)

from .noise import GaussianNoise, IncidenceModel, NoNoise, UniformNoise
from .world import LrfModel, MixedPixels, Plate, mounting_with_error, paper_beam_angles

# The two set-ups of the paper: d (m), plate distance along z_w (m), last wrist stop (deg; None =
# a full turn).
GEOMETRIES = {
    "paper": {"offset": 0.115, "distance": 0.8, "end_deg": None},
    "prototype": {"offset": 0.0687, "distance": 0.58, "end_deg": 300.0},
}

# The three readings of the paper's "±10 mm" (Sec. 3.1): the noise model and the scale of a
# given half-width h: uniform in ±h; Gaussian with h = 3σ; Gaussian with σ = h.
NOISE_READINGS = {
    "uniform": ("uniform", 1.0),
    "gauss3sigma": ("gaussian", 1.0 / 3.0),
    "gauss": ("gaussian", 1.0),
}


# What a real hand-eye LRF adds, at the sizes that reproduce the paper's prototype (Sec. 4):
# fitted by bench/reproduce.py to the errors the paper quotes (docs/results.md, section 5) and
# rounded; reproduce.py warns when its fit moves away from these. Keywords of paper_sweeps.
PROTOTYPE_MODEL = {
    "noise_model": "gaussian",
    "noise": 0.014,  # σ (m)
    "mounting_error_rpy": (0.0, math.radians(0.91), 0.0),  # pitch of the central axis
    "incidence": IncidenceModel(0.0, 0.148),  # range bias 148 mm x (1/cos γ - 1)
}


def noise_sigma(reading: str, half_width: float) -> float:
    """The standard deviation (m) of a noise reading of ``half_width``: h/√3, h/3 or h."""
    model, scale = _reading(reading)
    return half_width * scale / math.sqrt(3.0) if model == "uniform" else half_width * scale


def _reading(reading: str):
    try:
        return NOISE_READINGS[reading]
    except KeyError:
        raise ValueError(
            f"unknown noise reading {reading!r}; choose one of {', '.join(NOISE_READINGS)}"
        ) from None


def _noise_model(noise: float, noise_model: str):
    if noise == 0:
        return NoNoise()
    if noise_model == "uniform":
        return UniformNoise(noise)
    if noise_model == "gaussian":
        return GaussianNoise(noise)
    if noise_model in NOISE_READINGS:
        model, scale = NOISE_READINGS[noise_model]
        return _noise_model(noise * scale, model)
    raise ValueError(
        "noise_model must be 'uniform', 'gaussian' or a reading "
        f"({', '.join(NOISE_READINGS)}), got {noise_model!r}"
    )


def _lrf(
    tilt,
    noise,
    noise_model,
    seed,
    distance,
    offset,
    plate_size,
    mounting_error_translation,
    mounting_error_rpy,
    incidence,
    mixed_pixels,
):
    nominal = Mounting.with_offset(offset)
    true = mounting_with_error(nominal, mounting_error_translation, mounting_error_rpy)
    plate = Plate.paper(tilt, distance, size=plate_size)
    lrf = LrfModel(
        plate,
        true,
        noise=_noise_model(noise, noise_model),
        seed=seed,
        incidence=incidence,
        mixed_pixels=mixed_pixels,
    )
    return nominal, plate, lrf


def paper_sweep(
    tilt: float,
    step_deg: float = 10.0,
    noise: float = 0.010,
    seed=0,
    distance: float = 0.8,
    offset: float = 0.115,
    scan_angle_deg: float = 40.0,
    noise_model: str = "uniform",
    plate_size=(0.0, 0.0),
    end_deg: float | None = None,
    mounting_error_translation=(0.0, 0.0, 0.0),
    mounting_error_rpy=(0.0, 0.0, 0.0),
    incidence: IncidenceModel = IncidenceModel(),
    mixed_pixels: MixedPixels = MixedPixels(),
) -> tuple[PlaneModel, Sweep]:
    """One simulated sweep of the paper's Sec. 3.1 set-up. ``noise`` is the uniform half-width
    (or the Gaussian σ with ``noise_model="gaussian"``; or the half-width of a reading of
    NOISE_READINGS) in metres; the plate is unbounded by default. Wrist stops: a full turn
    (m = 360°/Δθw), or 0..``end_deg`` inclusive (the prototype's 0..300°: m = 300°/Δθw + 1).
    The options after ``end_deg`` are what a real LRF adds (module doc). Returns the true plane
    and the sweep in {W}."""
    nominal, plate, lrf = _lrf(
        tilt,
        noise,
        noise_model,
        seed,
        distance,
        offset,
        plate_size,
        mounting_error_translation,
        mounting_error_rpy,
        incidence,
        mixed_pixels,
    )
    a = paper_beam_angles(math.radians(scan_angle_deg))
    psi = wrist_angles(
        math.radians(step_deg), 0.0, None if end_deg is None else math.radians(end_deg)
    )
    reading = lrf.measure(a, psi)
    return plate.plane, scans_to_sweep(reading.ranges, a, psi, nominal)


@dataclass
class SweepBatch:
    """``trials`` independent draws of one sweep: the beams (as the detector assembles them,
    with the nominal mounting) and a range per trial and beam (non-finite: no reading)."""

    plane: PlaneModel  # the true plate
    origins: np.ndarray  # (n, 3) nominal beam origins in {W}
    directions: np.ndarray  # (n, 3) nominal unit directions
    ranges: np.ndarray  # (trials, n) metres; +inf / NaN where the beam gave no reading
    scan_index: np.ndarray  # (n,)
    wrist_angles: np.ndarray  # (m,)

    @property
    def trials(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def valid(self) -> np.ndarray:
        """(trials, n): the beams with a reading."""
        return np.isfinite(self.ranges)

    def points(self) -> np.ndarray:
        """(trials, n, 3) points in {W}; rows without a reading hold the beam origin (mask them
        with ``valid``)."""
        r = np.where(self.valid, self.ranges, 0.0)
        return self.origins[None] + r[..., None] * self.directions[None]

    def sweep(self, trial: int) -> Sweep:
        """Trial ``trial`` as a Sweep (its valid beams only), for the per-sweep estimators."""
        keep = self.valid[trial]
        r = self.ranges[trial][keep]
        o, u = self.origins[keep], self.directions[keep]
        return Sweep(
            points=o + r[:, None] * u,
            origins=o,
            directions=u,
            ranges=r,
            scan_index=self.scan_index[keep],
            wrist_angles=self.wrist_angles,
        )


def paper_sweeps(
    tilt: float,
    step_deg: float,
    trials: int,
    noise: float = 0.010,
    seed=0,
    geometry: str | None = None,
    distance: float = 0.8,
    offset: float = 0.115,
    end_deg: float | None = None,
    scan_angle_deg: float = 40.0,
    noise_model: str = "uniform",
    plate_size=(0.0, 0.0),
    mounting_error_translation=(0.0, 0.0, 0.0),
    mounting_error_rpy=(0.0, 0.0, 0.0),
    incidence: IncidenceModel = IncidenceModel(),
    mixed_pixels: MixedPixels = MixedPixels(),
) -> SweepBatch:
    """``trials`` sweeps of one set-up in one vectorised draw (LrfModel.measure with trials):
    the arguments of paper_sweep; ``geometry`` ("paper" or "prototype", GEOMETRIES) sets
    ``distance``, ``offset`` and ``end_deg`` at once."""
    if geometry is not None:
        try:
            g = GEOMETRIES[geometry]
        except KeyError:
            raise ValueError(
                f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}"
            ) from None
        distance, offset, end_deg = g["distance"], g["offset"], g["end_deg"]
    nominal, plate, lrf = _lrf(
        tilt,
        noise,
        noise_model,
        seed,
        distance,
        offset,
        plate_size,
        mounting_error_translation,
        mounting_error_rpy,
        incidence,
        mixed_pixels,
    )
    a = paper_beam_angles(math.radians(scan_angle_deg))
    psi = wrist_angles(
        math.radians(step_deg), 0.0, None if end_deg is None else math.radians(end_deg)
    )
    reading = lrf.measure(a, psi, trials=int(trials), mm=False)
    o, u = beam_rays(a, psi, nominal)
    o = np.broadcast_to(o, u.shape).reshape(-1, 3)
    u = u.reshape(-1, 3)
    scan = np.repeat(np.arange(psi.shape[0]), a.shape[0])
    return SweepBatch(
        plane=plate.plane,
        origins=np.ascontiguousarray(o),
        directions=np.ascontiguousarray(u),
        ranges=reading.ranges.reshape(int(trials), -1),
        scan_index=scan,
        wrist_angles=psi,
    )
