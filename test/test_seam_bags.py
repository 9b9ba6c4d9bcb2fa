"""``hlrf_bag detect --seam`` on the sample seam bags (bags/seam_*, recorded through the graph
by scripts/make_sample_bags.py): the offline rebuild finds the joint DetectSeam found live, with
the recorded truth (/sim/seam) within the seam's measured spread."""

import json
import subprocess
from pathlib import Path

import pytest

from graph_helpers import SEAM_MEAN_ERR, bound
from hlrf_bag.bag import Bag
from hlrf_bag.detect import detect_seams

ROOT = Path(__file__).resolve().parents[1]
HLRF_BAG = ROOT / "install" / "hlrf_bag" / "lib" / "hlrf_bag" / "hlrf_bag"
MEAN_ERR = SEAM_MEAN_ERR


@pytest.mark.parametrize("joint", ["fillet", "lap"])
def test_a_recorded_seam_sweep_gives_its_seam_offline(joint):
    bag = Bag(ROOT / "bags" / f"seam_{joint}")
    rows, inputs = detect_seams(bag)
    assert len(rows) == 1, [r.problems for r in rows]
    r = rows[0]
    assert r.kind == "continuous" and r.points > 10000
    assert r.joint == joint and not r.problems, r.problems
    assert r.truth_joint == joint  # the truth was recorded
    mean_ang, mean_pos = MEAN_ERR[joint]
    assert r.direction_error_deg < bound(mean_ang)
    assert r.position_error * 1000 < bound(mean_pos)
    # What the live detector published while recording: the same joint.
    live = [bag.decode(m) for m in bag.messages if m.topic == "/seam"]
    assert len(live) == 1 and live[0].joint_type == joint


def test_detect_seam_on_the_command_line_gives_json_and_names_a_plate_without_seam():
    out = subprocess.run(
        [str(HLRF_BAG), "detect", str(ROOT / "bags" / "seam_lap"), "--seam", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert rows[0]["joint"] == "lap" and abs(rows[0]["step"] - 0.010) < 0.001
    # A single plate: every sweep reported, each with the reason it has no seam.
    out = subprocess.run(
        [str(HLRF_BAG), "detect", str(ROOT / "bags" / "continuous_tilt20"), "--seam"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "no seam: no_seam: one plate only" in out.stdout
    out = subprocess.run(
        [str(HLRF_BAG), "detect", str(ROOT / "bags" / "seam_lap"), "--seam", "--expected", "weld"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "--expected" in out.stderr
