"""The examples in examples/ run against the sim graph (bringup) as a user would run them."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.graph


def run_example(*args, timeout=300):
    return subprocess.run(
        [sys.executable, str(ROOT / "examples" / "robot_program.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("mode", ["stop_and_go", "continuous"])
def test_the_robot_program_aligns_and_reads_the_plate_in_base_link(procs, ros, mode):
    procs.node("hlrf_bringup", "bringup")
    ros.wait_for_nodes(
        {"sim_node", "plane_detector", "alignment_server"}, timeout=40.0, procs=procs
    )
    r = run_example("--reference", "5", *(["--continuous"] if mode == "continuous" else []))
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"({mode})" in r.stdout and "plate in base_link" in r.stdout, r.stdout


def test_the_robot_program_reports_an_outcome_it_must_not_act_on(procs, ros):
    """θref below the sim's manipulator error: the loop cannot converge; the program says so
    and exits 1 (it does not act on an unaligned torch)."""
    procs.node("hlrf_bringup", "bringup")
    ros.wait_for_nodes(
        {"sim_node", "plane_detector", "alignment_server"}, timeout=40.0, procs=procs
    )
    r = run_example("--reference", "0.05")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "not aligned (" in r.stderr, r.stderr


def test_the_robot_program_refuses_bad_arguments():
    r = run_example("--reference", "-1", timeout=60)
    assert r.returncode == 2 and "--reference" in r.stderr, r.stderr
