"""ROS glue shared by every palm pickup node (no algorithm lives here)."""
