<?xml version="1.0" encoding="UTF-8"?>
<!--
  hlrf's Fast DDS profile for a graph across hosts (HLRF_DISCOVERY=subnet, or
  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET before scripts/env.sh; see hlrf_common/dds.py).
  The same settings as fastdds_localhost.xml, each for the same measured reason (docs/dds.md),
  with Fast DDS's own discovery (multicast on the subnet) and its built-in UDPv4 transport
  (no shared memory).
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
