"""θref calibration and the Fig. 4 loop (pure), and alignment_server in the graph."""

import asyncio
import math
from types import SimpleNamespace

import numpy as np
import pytest

from hlrf_alignment.calibration import CalibrationError, CalibrationTable, ErrorCurve, error_curve
from hlrf_alignment.loop import DetectionRefused, LoopConfig, run_alignment

R = math.radians


def curve(max_errors_deg, tilts_deg=(0, 10, 20, 30)):
    e = np.radians(max_errors_deg)
    return ErrorCurve("pca", R(30), np.radians(tilts_deg), e * 0.25, e * 0.75, 100)


def test_reference_angle_interpolates_where_the_curve_meets_the_tolerance():
    c = curve([0.02, 0.03, 0.05, 0.09])
    # 0.04 lies halfway between 10 deg (0.03) and 20 deg (0.05).
    assert math.degrees(c.reference_angle(R(0.04))) == pytest.approx(15.0)
    assert math.degrees(c.reference_angle(R(0.03))) == pytest.approx(10.0)
    assert math.degrees(c.reference_angle(R(1.0))) == pytest.approx(
        30.0
    )  # never reached: the table's end
    with pytest.raises(CalibrationError, match="above ET"):
        c.reference_angle(R(0.01))
    with pytest.raises(CalibrationError, match="tolerance"):
        c.reference_angle(0.0)


def test_table_round_trips_and_names_what_it_lacks():
    t = CalibrationTable([curve([0.02, 0.03, 0.05, 0.09])])
    t2 = CalibrationTable.from_dict(t.to_dict())
    assert t2.reference_angle("pca", R(30), R(0.04)) == pytest.approx(
        t.reference_angle("pca", R(30), R(0.04))
    )
    with pytest.raises(CalibrationError, match="no calibration for range_ml"):
        t2.reference_angle("range_ml", R(30), R(0.04))
    with pytest.raises(CalibrationError, match="curves"):
        CalibrationTable.from_dict({"nope": 1})
    with pytest.raises(CalibrationError, match="increasing"):
        CalibrationTable.from_dict(
            {"curves": [{**t.to_dict()["curves"][0], "tilts_deg": [0, 20, 10, 30]}]}
        )


def test_error_curve_measures_the_normal_error_of_a_known_estimator():
    """A fake estimator whose normal is off by exactly 0.1 deg: the curve must say 0.1 deg,
    sd 0."""
    from hlrf_geometry.geometry import PlaneModel, rot_x

    def sweep_fn(tilt, step_deg, seed):
        return PlaneModel.paper(tilt), SimpleNamespace(tilt=tilt)

    def fit(sweep, method):
        # A turn about x_w, which is perpendicular to every paper-plate normal: exactly 0.1 deg.
        return SimpleNamespace(normal=rot_x(R(0.1)) @ PlaneModel.paper(sweep.tilt).normal)

    c = error_curve(fit, sweep_fn, "fake", R(30), np.radians([0, 10, 20]), trials=5)
    np.testing.assert_allclose(np.degrees(c.mean_error), 0.1, atol=1e-9)
    np.testing.assert_allclose(c.std_error, 0.0, atol=1e-12)


def test_shipped_calibration_file_loads():
    from pathlib import Path

    import yaml

    path = (
        Path(__file__).resolve().parents[1]
        / "src"
        / "hlrf_alignment"
        / "config"
        / "calibration.yaml"
    )
    t = CalibrationTable.from_dict(yaml.safe_load(path.read_text()))
    assert ("pca", 30.0) in t.curves and ("range_ml", 180.0) in t.curves
    assert all(c.trials >= 200 for c in t.curves.values())


class FakeCell:
    """A pure stand-in for detect/align in a unit test of the loop: the plate angle measured
    before alignment k is angles[k]; ``refuse_align`` makes /align_tool refuse; ``unsound`` is
    the number of refusals the detector gives before a good measurement; ``sd`` the normal's
    standard deviation in degrees (isotropic, so sqrt(trace) = sd)."""

    def __init__(self, angles, refuse_align=False, unsound=0, sd=0.05):
        self.angles = list(angles)
        self.refuse_align = refuse_align
        self.unsound = unsound
        self.aligned = 0
        self.detections = 0
        var = R(sd) ** 2 / 2.0
        self.cov = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 0.0]
        self.asked = []

    async def detect(self):
        self.detections += 1
        if self.unsound > 0:
            self.unsound -= 1
            raise DetectionRefused("unsound plane: rms residual 27.1 mm above max_rms 12.0 mm")
        a = self.angles[min(self.aligned, len(self.angles) - 1)]
        return SimpleNamespace(
            plane_angle=R(a),
            normal=(0.0, 0.0, -1.0),
            rms_residual=0.005,
            num_points=1254,
            normal_covariance=self.cov,
        )

    async def align(self, normal):
        if self.refuse_align:
            return False, "rotation above the limit", 0.0
        self.aligned += 1
        return True, "ok", 0.1


def loop(cell, ref_deg, iters=5, cap_deg=35.0, tol_deg=0.0, curve=None, events=None):
    cfg = LoopConfig(R(ref_deg), iters, R(cap_deg), R(tol_deg), max_error=curve)
    fb = (lambda *e: events.append(e)) if events is not None else (lambda *e: None)
    return asyncio.run(run_alignment(cell.detect, cell.align, cfg, fb))


def test_loop_stops_as_soon_as_theta_n_is_below_theta_ref():
    cell = FakeCell([20.0, 3.0, 0.5])
    events = []
    out = loop(cell, 5.0, events=events)
    assert out.success and out.outcome == "converged" and out.iterations == 2
    assert cell.aligned == 1
    assert [round(math.degrees(m.plane_angle), 6) for m in out.measurements] == [20.0, 3.0]
    # The correction asked after the first measurement is its θn; none after the last.
    assert [round(math.degrees(m.correction), 6) for m in out.measurements] == [20.0, 0.0]
    assert [s for _i, _a, s in events] == [
        "measuring",
        "measuring",
        "aligning",
        "measuring",
        "measuring",
    ]


def test_loop_gives_up_after_max_iterations_and_when_alignment_is_refused():
    # One alignment leaves 5.2° (θref 5°, a measurement good to 1°): not yet conclusive, but
    # max_iterations = 2 ends the loop there.
    out = loop(FakeCell([20.0, 5.2], sd=0.5), 5.0, iters=2)
    assert not out.success and out.outcome == "max_iterations" and out.iterations == 2
    assert "still above" in out.message
    cell = FakeCell([20.0], refuse_align=True)
    out = loop(cell, 5.0, iters=3)
    assert not out.success and out.outcome == "failed" and out.iterations == 1
    assert "could not be aligned" in out.message
    with pytest.raises(ValueError):
        LoopConfig(0.0, 3, R(35.0))
    with pytest.raises(ValueError):
        LoopConfig(R(5.0), 0, R(35.0))


def test_a_correction_above_the_cap_is_never_asked():
    cell = FakeCell([60.0, 3.0])
    out = loop(cell, 5.0, cap_deg=35.0)
    assert not out.success and out.outcome == "refused" and cell.aligned == 0
    assert "max_correction" in out.message and "60.000" in out.message


def test_an_unsound_measurement_is_repeated_once_then_the_loop_stops():
    cell = FakeCell([20.0, 3.0], unsound=1)
    out = loop(cell, 5.0)
    assert out.success and cell.detections == 3  # refused, repeated, then aligned and measured
    assert out.measurements[0].status.startswith("refused")
    cell = FakeCell([20.0, 3.0], unsound=2)
    out = loop(cell, 5.0)
    assert not out.success and out.outcome == "refused" and cell.aligned == 0
    assert "refused twice" in out.message and "rms residual" in out.message


def test_a_normal_less_certain_than_the_tolerance_is_refused():
    out = loop(FakeCell([3.0], sd=0.08), 5.0, tol_deg=0.04)
    assert not out.success and out.outcome == "refused" and "uncertainty" in out.message
    out = loop(FakeCell([3.0], sd=0.03), 5.0, tol_deg=0.04)
    assert out.success
    # A covariance that is not finite (a degenerate 3-point plane) is refused too.
    cell = FakeCell([3.0])
    cell.cov = [math.inf] * 9
    assert loop(cell, 5.0, tol_deg=0.04).outcome == "refused"


def paper_prototype_curve(step):
    """The maximum error |Eθ| + σθ of the paper's prototype (Sec. 4.2): rising from ET = 1.5°
    at θref. Δθw = 180°: 1.5° at 4.316°, 1.5435° at 4.9123°, 1.6391° at 6.2316°, 1.7168° at
    7.3030° (the paper's numbers); Δθw = 30°: 1.5° at θref = 7.21°. Interpolated linearly."""
    if step == 180:
        t, e = [0.0, 4.316, 4.9123, 6.2316, 7.3030, 30.0], [1.30, 1.5, 1.5435, 1.6391, 1.7168, 3.3]
    else:
        t, e = [0.0, 7.21, 30.0], [0.9, 1.5, 3.0]
    return lambda theta: R(float(np.interp(math.degrees(theta), t, e)))


def test_the_papers_fig_8_case_is_seen_not_to_converge():
    # Δθw = 180°, ET = 1.5°, Em = 3°: θref 4.316°. A 20° plate: after one alignment the paper
    # measures 6.2316° (its ②): the manipulator leaves at least 6.2316 - 1.6391 = 4.59° > θref.
    cell = FakeCell([20.0, 6.2316, 4.6391, 4.6])
    out = loop(cell, 4.316, iters=5, curve=paper_prototype_curve(180))
    assert not out.success and out.outcome == "cannot_converge"
    assert out.iterations == 2 and cell.aligned == 1  # stopped before a useless 2nd alignment
    em = out.measurements[1].implied_mechanical_error
    assert math.degrees(em) == pytest.approx(6.2316 - 1.6391, abs=1e-6)
    assert "smaller wrist step" in out.message and "more accurate manipulator" in out.message
    # A 10° plate (its ①): 4.9123° after one alignment leaves at least 3.37° < θref, but the
    # next measurement is expected at ~4.9° > θref; the second alignment leaves 4.5435° (④):
    # the same again, so the loop stops after 3 measurements.
    cell = FakeCell([10.0, 4.9123, 4.5435, 4.5])
    out = loop(cell, 4.316, iters=5, curve=paper_prototype_curve(180))
    assert out.outcome == "cannot_converge" and out.iterations == 3 and cell.aligned == 2


def test_the_papers_fig_7_case_converges_in_two_measurements():
    # Δθw = 30°: θref 7.21°; one alignment (Em = 3°) leaves ~3.1°, below θref.
    for first, second in ((10.0, 3.05), (20.0, 3.1), (30.0, 3.2)):
        out = loop(FakeCell([first, second]), 7.21, curve=paper_prototype_curve(30))
        assert out.success and out.outcome == "converged" and out.iterations == 2
