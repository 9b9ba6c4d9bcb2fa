<?xml version="1.0" encoding="UTF-8"?>
<!--
  hlrf's Fast DDS profile for a graph across hosts (HLRF_DISCOVERY=subnet, or
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET before scripts/env.sh; see hlrf_common/dds.py).
  The same settings as fastdds_localhost.xml, each for the same measured reason (docs/dds.md),
  with Fast DDS's own discovery (multicast on the subnet) and its built-in UDPv4 transport
  (no shared memory).
  * Reliable writers send a heartbeat every 100 ms (Fast DDS: 3 s). Over UDP a burst can lose
    samples (a replay at rate 0: 200 small messages in 3 ms); the reader asks for them again
    only after a heartbeat, so the tail came 3 s late, or never when the writer's process
    exited first: test_play_publishes_everything_at_the_recorded_timing[0.0-0.0] failed 2 of 6
    runs with 3 s, 0 of 10 with 100 ms (a CI failure, 2026-12-21, lost the last 13 of 100).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="hlrf_subnet" is_default_profile="true">
    <rtps>
      <builtinTransports>UDPv4</builtinTransports>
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
