"""Rosbag2 recording, replay and reading helpers of smnac_ros (see :mod:`smnac_ros.bag.io`)."""
