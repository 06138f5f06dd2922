<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for a graph started on one machine (smnac demo, the tests).

  A new participant announces itself a few times at start; when another process misses those
  announcements (it happens on a busy machine), the two find each other only at the next
  periodic announcement, every 3 s by default, so a graph took 1.5 s or 4.5 s to connect
  at random. Announcing every 0.2 s bounds that wait; on localhost the traffic is negligible.
  smnac_ros.graph.graph_env points FASTRTPS_DEFAULT_PROFILES_FILE here unless one is set.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="smnac_ros_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>200000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
