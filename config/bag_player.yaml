# bag_player: replay a rosbag2 bag with its recorded timing and QoS.
#   bag_player --ros-args --params-file config/bag_player.yaml -p bag:=run1
bag_player:
  ros__parameters:
    rate: 1.0                 # 1.0 = recorded timing, 2.0 = twice as fast
    loop: false               # start again at the end
    topics: []                # subset of the bag's topics; empty = all
    start_offset: 0.0         # s into the bag (latched topics get their state at that time)
    publish_clock: false      # publish /clock from the bag time (for use_sim_time nodes)
    clock_rate: 50.0          # Hz (wall time) of /clock
    wait_for_subscribers: 0   # wait until every topic has this many subscribers (0 = no)
    wait_timeout: 10.0        # s, then play anyway
    start_delay: 0.0          # s to wait for discovery before playing
