"""
Rosbag2 reading, writing, recording and replay of smnac_ros, on top of :mod:`rosbags`.

One module a job: :mod:`~smnac_ros.bag.reader` (open, summarise and read a bag),
:mod:`~smnac_ros.bag.writer` (write one all or nothing), :mod:`~smnac_ros.bag.recovery` (the
recorder's writer that survives a full disk, and the recovery of a bag left unclosed),
:mod:`~smnac_ros.bag.qos` (QoS profiles between rclpy and bag metadata),
:mod:`~smnac_ros.bag.errors` (what rosbags raises, as a BagError),
:mod:`~smnac_ros.bag.storage` and :mod:`~smnac_ros.bag.typestore` (the storage formats and the
message types), :mod:`~smnac_ros.bag.reference` (a recorded reference, to run again); and the
bag nodes' logic without ROS: :mod:`~smnac_ros.bag.topics`, :mod:`~smnac_ros.bag.playback`,
:mod:`~smnac_ros.bag.recording`.
"""
