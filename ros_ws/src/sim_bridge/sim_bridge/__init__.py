"""PyBullet hardware emulation of the palm pickup robots over standard ROS 2 topics."""
