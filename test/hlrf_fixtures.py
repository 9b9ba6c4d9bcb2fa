"""Shared fixtures (a pytest plugin, loaded by conftest.py). Every test run gets its own
ROS_DOMAIN_ID (held by a lock file, so concurrent runs on one host never share one) and
localhost-only discovery."""

from __future__ import annotations

import fcntl
import os
import random
from pathlib import Path

import pytest

from harness import ProcessGroup, RosClient
from hlrf_common import dds

SHARED = Path(__file__).resolve().parents[2] / "shared"
_domain_lock = None


def _claim_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..100 that no other test run on this host holds."""
    global _domain_lock
    ids = list(range(1, 101))
    random.Random(os.getpid()).shuffle(ids)
    for d in ids:
        f = open(f"/tmp/hlrf-ros-domain-{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _domain_lock = f  # held until this process exits
        return d
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100 on this host")


def pytest_configure(config):
    # Each pytest-xdist worker (make test runs two) gets a domain of its own: the workers inherit
    # the controller's environment, and two graphs on one domain would see each other's topics.
    if "HLRF_TEST_DOMAIN_ID" not in os.environ or "PYTEST_XDIST_WORKER" in os.environ:
        os.environ["HLRF_TEST_DOMAIN_ID"] = str(_claim_domain_id())
    os.environ["ROS_DOMAIN_ID"] = os.environ["HLRF_TEST_DOMAIN_ID"]
    dds.apply("localhost")  # hlrf's Fast DDS profile, discovery on this host (docs/dds.md)
    os.environ["PYTHONUNBUFFERED"] = "1"


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} discovery "
        f"{os.environ.get('HLRF_DISCOVERY')} ({os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')})"
    )


@pytest.fixture
def procs(tmp_path, request):
    """Starts nodes as separate processes; stops them all at the end of the test, pass or fail,
    and prints their logs when the test failed."""
    group = ProcessGroup(tmp_path / "logs")
    yield group
    group.close()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        print(group.logs())


@pytest.fixture
def ros():
    """An rclpy client node in the test process (own context, spun in a thread)."""
    client = RosClient()
    yield client
    client.close()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.fail(f"../shared not found at {SHARED}: the tests read reference data from it")
    return SHARED


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)
