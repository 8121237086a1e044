<?xml version="1.0" encoding="UTF-8"?>
<!--
  Loaded by the reentry_id_ros nodes (FASTRTPS_DEFAULT_PROFILES_FILE) unless the caller names
  a profiles file. A reliable writer sends its periodic heartbeat every 20 ms instead of Fast DDS's
  default 3 s, so Publisher.wait_for_all_acked (the simulator's and player's flow control, the
  final waits before a node exits) returns within milliseconds once the readers have the data.
  ROS QoS (reliability, history, depth, durability) still comes from the nodes.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="reentry_id_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>20000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
