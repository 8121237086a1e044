"""Thin ROS 2 nodes that adapt messages to and from the numerical core."""
