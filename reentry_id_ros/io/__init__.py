"""File I/O: ROS 2 MCAP bags (no DDS)."""
