"""The DDS set-up (hlrf_common.dds, docs/dds.md) through real participants: no response is lost
when a service is called the moment it is discovered, no shared memory is used, and a new
participant sees a running graph quickly."""

import os
from pathlib import Path

import pytest
from fresh_services import probe, summary


@pytest.mark.graph
def test_no_response_is_lost_calling_fresh_servers_the_moment_they_appear(procs, ros):
    """200 fresh participants, each serving a fresh service called as soon as it is ready.
    With rmw's own LOCALHOST set-up this lost 1 response in 200 ("client will not receive
    response": the server waited 100 ms for the client's reader) and each server took a median
    2 s to appear (`make bench BENCH=stalls` measures both set-ups)."""
    r = probe(procs, ros, 200)
    assert not r["lost"], summary(r)


@pytest.mark.graph
def test_no_shared_memory_segment_is_opened(procs, ros):
    """Fast DDS's shared-memory transport (whose port health check stalled publishers with the
    GIL held) is not used: no fastrtps_* segment of this run's participants in /dev/shm."""
    from graph_helpers import start_graph

    before = {p.name for p in Path("/dev/shm").glob("fastrtps_*")}
    start_graph(procs, ros)
    ros.wait_for(lambda: {"sim_node", "plane_detector"} <= ros.node_names(), 20.0, "the graph")
    new = {p.name for p in Path("/dev/shm").glob("fastrtps_*")} - before
    assert not new, f"shared-memory segments opened: {sorted(new)}"
    assert os.environ["HLRF_DISCOVERY"] == "localhost"


@pytest.mark.parametrize("name", ["fastdds_localhost.xml", "fastdds_subnet.xml"])
def test_the_profiles_are_strict_xml_with_the_measured_settings(name):
    """Fast DDS's parser forgives what a strict one refuses (a "--" in a comment): both profiles
    parse strictly, and carry the settings docs/dds.md measured."""
    import xml.etree.ElementTree as ET

    root = ET.parse(Path(__file__).resolve().parents[1] / "src/hlrf_common/config" / name)
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = root.find("f:data_writer[@is_default_profile='true']", ns)
    hb = writer.find("f:times/f:heartbeatPeriod", ns)
    assert (hb.find("f:sec", ns).text, hb.find("f:nanosec", ns).text) == ("0", "100000000")
    service = root.find("f:data_writer[@profile_name='service']", ns)
    wait = service.find("f:qos/f:reliability/f:max_blocking_time/f:sec", ns)
    assert wait.text == "1"
