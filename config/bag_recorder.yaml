# bag_recorder: record topics into a rosbag2 bag (version 9). `output` has no default that
# would make sense twice (the recorder refuses an existing path): pass it on the command line,
#   bag_recorder --ros-args --params-file config/bag_recorder.yaml -p output:=run1
bag_recorder:
  ros__parameters:
    storage: mcap             # mcap or sqlite3
    topics: []                # topic names; empty = every topic, also ones appearing later
    exclude: ['/rosout', '/parameter_events']   # never recorded when recording every topic
    discovery_period: 0.5     # s between two scans of the graph for new topics
    status_period: 5.0        # s between two "N messages written" log lines (0 = never)
    flush_period: 1.0         # s between flushes to disk (bounds what a SIGKILL loses; 0 = off)
    queue_depth: 1000         # depth of each recording subscription
