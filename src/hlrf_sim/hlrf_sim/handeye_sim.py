"""Sweeps of one plate fixed in the robot's base frame {B}, taken at several wrist poses: the data
of the hand-eye calibration (``hlrf_geometry.handeye_data``; hlrf_perception.handeye solves it).

Pure numpy, no rclpy, and no geometry of its own: the plate is moved into each pose's wrist frame
({W} at wrist angle 0) with ``Plate.transformed`` and measured by the same ``LrfModel`` (beam
rays, ranges, limits, noise, outliers) the rest of the simulator uses, with the TRUE mounting.
"""

from __future__ import annotations

import math

import numpy as np

from hlrf_geometry.geometry import Mounting, wrist_angles
from hlrf_geometry.handeye_data import HandEyeSweep, check_pose

from .noise import NoNoise, Outliers
from .world import LrfModel, Plate, paper_beam_angles


def plate_in_wrist(plate_b: Plate, pose) -> Plate:
    """The plate (given in {B}) in the wrist frame of the pose B_W T: x_w = R^T (x_b - t)."""
    t = check_pose(pose)
    r = t[:3, :3]
    return plate_b.transformed(r.T, -r.T @ t[:3, 3])


def sweeps_at_poses(
    plate_b: Plate,
    poses,
    mounting: Mounting = Mounting(),
    noise=NoNoise(),
    outliers: Outliers = Outliers(),
    seed: int | None = 0,
    beam_angles=None,
    wrist_angles_=None,
) -> list[HandEyeSweep]:
    """One sweep per pose of the plate fixed in {B}, measured with ``mounting`` (the true one);
    default fan: the paper's 114 beams; default wrist angles: 0..300 deg every 10 deg. One
    generator (``seed``) for the whole set, so one seed gives the same bytes."""
    a = paper_beam_angles() if beam_angles is None else np.asarray(beam_angles, dtype=float)
    psi = (
        wrist_angles(math.radians(10.0), 0.0, math.radians(300.0))
        if wrist_angles_ is None
        else np.asarray(wrist_angles_, dtype=float)
    )
    lrf = LrfModel(plate_b, mounting, noise=noise, outliers=outliers, seed=seed)
    out = []
    for pose in poses:  # a loop over poses; each sweep is one vectorised measurement
        lrf.plate = plate_in_wrist(plate_b, pose)
        out.append(HandEyeSweep(lrf.measure(a, psi).ranges, a, psi, pose))
    return out
