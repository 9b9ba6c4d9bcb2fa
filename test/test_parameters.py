"""What ROS tools read of the nodes' parameters (issue 20): every bounded numeric parameter
carries a floating_point_range / integer_range descriptor from the node's one parameter table
(so rqt_reconfigure and `ros2 param describe` show the limits), read-only ones say so, and a bad
value at start still gets the table's one-line error, not rclpy's exception."""

import math

import pytest

from graph_helpers import SIM_FAST

pytestmark = pytest.mark.graph

NODES = {
    "sim_node": ("hlrf_sim", "hlrf_sim.sim_node"),
    "plane_detector": ("hlrf_perception", "hlrf_perception.detector_config"),
    "alignment_server": ("hlrf_alignment", "hlrf_alignment.alignment_server"),
    "frames": ("hlrf_perception", "hlrf_perception.frames_node"),
}


def _table(module):
    import importlib

    m = importlib.import_module(module)
    return m.TABLE


def test_every_bounded_number_has_a_range_descriptor(procs, ros):
    from rcl_interfaces.srv import DescribeParameters

    procs.node("hlrf_sim", "sim_node", params=SIM_FAST)
    procs.node("hlrf_perception", "plane_detector")
    procs.node("hlrf_alignment", "alignment_server")
    procs.node("hlrf_perception", "frames")
    ros.wait_for_nodes(set(NODES), procs=procs)
    checked = 0
    for node, (_pkg, module) in NODES.items():
        table = _table(module)
        cli = ros.node.create_client(DescribeParameters, f"/{node}/describe_parameters")
        names = [p.name for p in table]
        resp = ros.call(cli, DescribeParameters.Request(names=names), timeout=20.0)
        got = {d.name: d for d in resp.descriptors}
        assert set(got) == set(names), node
        for p in table:
            d = got[p.name]
            assert d.read_only == p.read_only, (node, p.name)
            assert d.description == p.description, (node, p.name)
            bounded = (p.lo is not None or p.hi is not None) and not p.is_list
            if not bounded or p.allow_nonfinite or p.kind not in (int, float):
                assert not d.floating_point_range and not d.integer_range, (node, p.name)
                continue
            r = d.floating_point_range or d.integer_range
            assert len(r) == 1, (node, p.name, d)
            lo = r[0].from_value
            hi = r[0].to_value
            want_lo = p.lo if p.lo is not None else -math.inf
            want_hi = p.hi if p.hi is not None else math.inf
            if p.kind is int:
                assert d.integer_range and not d.floating_point_range, (node, p.name)
                assert lo == (math.ceil(want_lo) if p.lo is not None else -(2**63))
                assert hi == (math.floor(want_hi) if p.hi is not None else 2**63 - 1)
            else:
                assert d.floating_point_range and (lo, hi) == (want_lo, want_hi), (node, p.name)
            checked += 1
    assert checked >= 20, checked  # the tables have many bounded numbers


def test_a_bad_value_at_start_still_gets_the_tables_one_line_error(procs):
    p = procs.node("hlrf_alignment", "alignment_server", params={"max_correction": 3.0})
    assert p.proc.wait(30) == 2, p.output()
    out = p.output()
    assert "max_correction" in out and "3.0" in out and "Traceback" not in out, out
