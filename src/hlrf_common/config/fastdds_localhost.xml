<?xml version="1.0" encoding="UTF-8"?>
<!--
  hlrf's Fast DDS profile for a graph on one host (the default; see hlrf_common/dds.py, which
  loads it with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT). Every setting here was measured;
  the numbers and the commands are in docs/dds.md.

  * No shared-memory transport. rmw_fastrtps' own LOCALHOST range always adds Fast DDS's
    shared-memory transport (and ignores FASTDDS_BUILTIN_TRANSPORTS). Opening a peer's SHM port
    runs a health check that sleeps while holding the participant's send-resources mutex
    (SharedMemGlobal::open_port_internal, caught in the act with eu-stack), so every publish
    of the process waits ~0.3 s with the GIL held: the whole Python node stops. Data and
    discovery go over UDPv4 on 127.0.0.1 only.
  * Discovery kept on this host, as rmw's LOCALHOST does it: no multicast, the unicast
    metatraffic locator on loopback, 127.0.0.1 as the initial peer, 32 participants per host.
  * Participant announcements every 250 ms (Fast DDS: 3 s). A participant that joins is
    answered once by each peer; when that answer is lost the joiner waits for the peer's next
    periodic announcement: a fresh participant saw its server after a median 2.1 s (max 2.9 s)
    with 3 s, 0.34 s (0.49 s) with 0.5 s and 0.13 s (0.35 s) with 0.25 s.
  * A participant that stops announcing (a killed node) is forgotten after 5 s (Fast DDS: 20 s),
    so a goal is not sent to a dead driver's server for long (test_trust.py).
  * A service waits up to 1 s (rmw's default: 100 ms) for a new client's response reader to be
    matched before it sends the response (ros2/rmw_fastrtps#704, the profile named "service");
    with 100 ms, 1 response in 200 calls to fresh servers was dropped ("client will not receive
    response"), with 1 s none.
  * Reliable writers send a heartbeat every 100 ms (Fast DDS: 3 s). Over UDP a burst can lose
    samples (a replay at rate 0: 200 small messages in 3 ms); the reader asks for them again
    only after a heartbeat, so the tail came 3 s late, or never when the writer's process
    exited first: test_play_publishes_everything_at_the_recorded_timing[0.0-0.0] failed 2 of 6
    runs with 3 s, 0 of 10 with 100 ms (a CI failure, 2026-12-21, lost the last 13 of 100).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hlrf_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>

  <participant profile_name="hlrf_localhost" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>hlrf_udp_loopback</transport_id>
      </userTransports>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>5</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4/>
          </locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>

  <data_writer profile_name="hlrf_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>

  <data_writer profile_name="service">
    <qos>
      <reliability>
        <max_blocking_time>
          <sec>1</sec>
          <nanosec>0</nanosec>
        </max_blocking_time>
      </reliability>
    </qos>
  </data_writer>
</profiles>
