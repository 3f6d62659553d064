<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the sim_bridge node (loaded by sim_node.py unless the environment names a
     profile file already). Writers send a heartbeat every 0.1 s instead of Fast DDS's 3 s, so a
     sample a reliable subscriber (the bag recorder) missed is asked for and resent within 0.1 s,
     well inside the streams' history (docs/bags.md). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="sim_bridge_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
