# Reference trajectory of point h (figure eight of Eq. 57 by default).
#   reference_publisher --ros-args --params-file config/reference_publisher.yaml
reference_publisher:
  ros__parameters:
    trajectory: figure8     # figure8, ellipse, circle, excitation, file, bag
    trajectory_file: ''     # CSV with header t,x,y and optional vx,vy
    trajectory_bag: ''      # bag directory whose reference_trajectory is replayed (trajectory: bag)
    trajectory_bag_namespace: ''  # namespace of reference_trajectory in that bag, e.g. /robot1
    time_scale: 1.0
    rate: 20.0              # Hz, on the node clock (sim time with use_sim_time:=true)
    horizon: 1.0            # s ahead in each message (a time-stamped horizon); 0: one set-point
    horizon_step: 0.05      # s between horizon points (a grid fixed at time zero)
    start_time: -1.0        # time zero on the node clock (s); < 0: the clock at the first message
    frame_id: odom
