<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every node the project starts (sim_bridge/dds_profile.py; not when the
     environment names a profile file already). Writers send a heartbeat every 0.1 s instead of
     Fast DDS's 3 s, so a sample a reliable subscriber (the bag recorder) missed is asked for and
     resent within 0.1 s, well inside the streams' history (docs/bags.md). A service's response
     writer waits up to max_blocking_time for the client's response reader to match before it
     drops the answer ("failed to send response (timeout): client will not receive response");
     Fast DDS's 100 ms was too short on the loaded machine (a /plan_pickup answer was lost), so 2 s
     (rmw_fastrtps reads it from the writer's QoS: ros2/rmw_fastrtps#704). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="sim_bridge_writer" is_default_profile="true">
      <qos>
        <reliability><max_blocking_time><sec>2</sec><nanosec>0</nanosec></max_blocking_time></reliability>
      </qos>
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
