"""The README's main command prints a plane for the paper's Sec. 3.1 sweep."""

import re
import subprocess
import sys

import pytest


def run_demo(*args):
    return subprocess.run([sys.executable, "-m", "hlrf_bringup.demo", *args], capture_output=True, text=True, timeout=120)


def test_demo_prints_the_paper_sweep_plane_within_0_2_degrees():
    r = run_demo()
    assert r.returncode == 0, r.stderr
    rows = re.findall(r"^\s*([\d.]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s", r.stdout, re.M)
    assert [float(t) for t, *_ in rows] == [0.0, 10.0, 20.0, 30.0], r.stdout
    for tilt, n, theta_n, err in rows:
        assert int(n) == 4104
        assert abs(float(theta_n) - float(tilt)) < 0.2
        assert float(err) == pytest.approx(abs(float(theta_n) - float(tilt)), abs=2e-4)


@pytest.mark.parametrize("args,msg", [(["--step", "0"], "--step"), (["--noise", "-1"], "--noise"), (["--step", "abc"], "invalid float")])
def test_demo_rejects_bad_arguments_with_a_message(args, msg):
    r = run_demo(*args)
    assert r.returncode == 2
    assert msg in r.stderr
