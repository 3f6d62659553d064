"""MCAP bag tools in the rosbag2 layout: record, play, info; loss from sequence numbers."""
