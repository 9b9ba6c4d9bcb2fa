"""The soundness rules one by one (hlrf_perception.soundness, through the pipeline's judge): each
sweep below breaks exactly one rule, and the report names that rule alone, so each test fails
when its rule is removed (checked by hand: without the rule the sweep is reported sound)."""

import math

import numpy as np
import pytest

from hlrf_geometry.geometry import PlaneModel, beam_rays, ray_plane_ranges
from hlrf_perception import pipeline
from hlrf_perception.detector_config import DetectorConfig
from hlrf_perception.inputs import ScanData

INC = 2 * math.pi / 1024
A0 = (44 - 384) * INC  # the UBG's first step, as the sensor reports it
N = 725 - 44 + 1
PLATE = PlaneModel.paper(math.radians(20.0), 0.8)
STEP = PlaneModel.paper(math.radians(20.0), 0.75)  # a parallel plate 50 mm nearer
RNG = np.random.default_rng(7)


def scan_at(psi, noise=0.005, keep=None, second=None):
    """A scan of PLATE from wrist angle psi (uniform noise of ``noise`` m); ``keep``: only the
    first ``keep`` beams of the fan give a range; ``second``: another plane for the fan's
    right half (a second surface)."""
    from hlrf_geometry.geometry import Mounting

    beams = A0 + INC * np.arange(N)
    o, u = beam_rays(beams, [psi], Mounting())
    r = ray_plane_ranges(o, u, PLATE)[0]
    if second is not None:
        r2 = ray_plane_ranges(o, u, second)[0]
        r = np.where(beams > 0, r2, r)
    r = r + RNG.uniform(-noise, noise, r.size)
    if keep is not None:
        fan = np.flatnonzero(np.abs(beams) <= math.radians(20.0))
        r[fan[keep:]] = np.nan
    return ScanData(0, "laser", A0, A0 + (N - 1) * INC, INC, 0.0, 0.025, 0.02, 5.6, r)


def judge(scans_angles, **rules):
    cfg = DetectorConfig.from_values(rules)
    sg = pipeline.StopAndGo(cfg)
    for sc, psi in scans_angles:
        sg.add(sc, psi)
    return pipeline.judge(sg.swept(), "pca", cfg).report


def test_a_good_sweep_is_sound():
    rep = judge([(scan_at(p), p) for p in np.radians(np.arange(0.0, 301.0, 30.0))])
    assert rep.sound, rep.text()


def test_a_near_collinear_sweep_is_refused_by_the_eigenvalue_ratio_alone():
    """Two scans 0.5° apart: the points lie close to one line, the normal is undefined; every
    other rule passes (rms, scans, valid beams)."""
    rep = judge([(scan_at(0.0), 0.0), (scan_at(math.radians(0.5)), math.radians(0.5))])
    assert not rep.sound
    assert len(rep.problems) == 1 and "min_eigen_ratio" in rep.problems[0], rep.problems


def test_a_second_surface_is_refused_by_the_rms_alone():
    """A parallel plate 50 mm nearer under the fan's right half (a step, as a lap joint has):
    the points still span a well-defined plane (eigenvalue ratio passes), the rms does not."""
    other = STEP
    scans = [(scan_at(p, second=other), p) for p in np.radians(np.arange(0.0, 301.0, 30.0))]
    rep = judge(scans)
    assert not rep.sound
    assert len(rep.problems) == 1 and "max_rms" in rep.problems[0], rep.problems


def test_one_contributing_scan_is_refused_by_min_scans_alone():
    """One full scan and four that give 5 points each (below min_scan_points 10): a plane is
    defined (the short scans lie off the line) but only one scan contributes."""
    angles = np.radians([0.0, 60.0, 120.0, 180.0, 240.0])
    scans = [(scan_at(angles[0]), angles[0])] + [(scan_at(a, keep=5), a) for a in angles[1:]]
    rep = judge(scans, min_valid_fraction=0.0)
    assert not rep.sound
    assert len(rep.problems) == 1 and "min_scans" in rep.problems[0], rep.problems


@pytest.mark.parametrize("rule", ["min_eigen_ratio", "max_rms", "min_scans"])
def test_without_the_rule_each_such_sweep_would_pass(rule):
    """The negative control: with the one rule relaxed the same sweep is reported sound, so
    that rule alone refuses it."""
    if rule == "min_eigen_ratio":
        scans = [(scan_at(0.0), 0.0), (scan_at(math.radians(0.5)), math.radians(0.5))]
        rules = {"min_eigen_ratio": 1.0}
    elif rule == "max_rms":
        other = STEP
        scans = [(scan_at(p, second=other), p) for p in np.radians(np.arange(0.0, 301.0, 30.0))]
        rules = {"max_rms": 1.0}
    else:
        angles = np.radians([0.0, 60.0, 120.0, 180.0, 240.0])
        scans = [(scan_at(angles[0]), angles[0])] + [(scan_at(a, keep=5), a) for a in angles[1:]]
        rules = {"min_valid_fraction": 0.0, "min_scan_points": 5}  # the short scans count
    assert judge(scans, **rules).sound
