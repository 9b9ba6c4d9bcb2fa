"""Continuous sweeps of a joint world, computed offline (pure numpy, no rclpy): what a
DetectSeam goal's sweep holds, for the seam benchmark and tests.

The wrist turns ``start`` -> ``end`` on the sim's trapezoidal profile (WristModel); scans every
``scan_period``, each beam of the ``scan_angle`` fan at the wrist angle of its own time (the
mirror turns one step per scan_period / 1024), so the sweep is what ContinuousSweepAssembler
builds from a perfectly interpolated joint stream. The sweep is assembled with the nominal
mounting; the sensor measures with the true one (SimConfig's mounting errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hlrf_geometry.geometry import Sweep, beam_rays, scans_to_sweep

from .joints import SEAM_CELLS
from .sim import SimConfig, Simulation
from .world import paper_beam_angles


@dataclass
class JointSweep:
    sweep: Sweep
    labels: np.ndarray  # per point: the index of the world's plate its beam truly hit (-1: none)
    world: object  # the JointWorld (or Plate) in {W}
    duration: float  # s, the motion


def continuous_joint_sweep(
    config: SimConfig,
    velocity: float = 2.0,
    start: float = 0.0,
    end: float = math.radians(300.0),
    scan_angle: float = math.radians(40.0),
) -> JointSweep:
    """One continuous sweep of ``config``'s world (see the module doc)."""
    sim = Simulation(config)
    sim.wrist.initial = start
    sim.wrist.command(start, -10.0)
    sim.wrist.command(end, 0.0, velocity)
    t_end = sim.wrist.motion_end
    a = paper_beam_angles(scan_angle)
    spec = sim.spec
    t_first = np.arange(0.0, t_end, sim.scan_period)
    steps = (a - spec.angle_min) / spec.angle_increment  # fractional steps from AMIN
    tb = t_first[:, None] + steps[None, :] * sim.time_increment
    psi = sim.wrist.positions(tb)
    rd = sim.lrf.measure(a, psi, mm=False)
    sweep = scans_to_sweep(rd.ranges, a, psi, config.mounting())
    world = sim.plate
    if hasattr(world, "hits"):
        o, d = beam_rays(a, psi, config.true_mounting())
        _, idx = world.hits(np.broadcast_to(o, d.shape), d)
        with np.errstate(invalid="ignore"):
            keep = np.isfinite(rd.ranges)
        labels = idx[keep]
    else:
        labels = np.zeros(len(sweep), dtype=int)
    return JointSweep(sweep, labels, world, float(t_end))


# Where the seam lies against the beams changes with the seed by up to this much (m): with a
# fixed seam, which beams fall into a butt joint's gap or onto a lap's edge face would be the
# same in every seed, and the spread over seeds would only be the range noise's.
CELL_JITTER = 0.006


def seam_cell(case: str, seed: int = 0, **overrides) -> SimConfig:
    """The SimConfig of a seam cell (joints.SEAM_CELLS[case]) for ``seed``: its seam moved
    across by a seeded uniform draw in [0, CELL_JITTER) m; ``overrides`` on top."""
    kw = dict(SEAM_CELLS[case])
    jitter = np.random.default_rng([int(seed), 19]).uniform(0.0, CELL_JITTER)
    kw["joint_offset"] = kw.get("joint_offset", 0.0) + jitter
    kw.update(overrides)
    return SimConfig(seed=int(seed), **kw)
