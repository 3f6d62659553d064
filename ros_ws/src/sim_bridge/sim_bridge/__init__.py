"""PyBullet hardware emulation of the palm pickup robots over standard ROS 2 topics, and MCAP bag record/play/info tools compatible with rosbag2."""
