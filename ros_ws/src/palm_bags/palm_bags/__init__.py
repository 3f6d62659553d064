"""MCAP bag tools in the rosbag2 layout: record, play, info, reindex; loss from sequence numbers."""
