# A planner's path (nav_msgs/Path on plan, for base_link) as the reference of point h.
#   path_reference --ros-args --params-file config/path_reference.yaml -r plan:=/plan
path_reference:
  ros__parameters:
    a: 0.2                        # point h ahead of the axle (m): the path is extended by it
    max_speed: 0.3                # reference speed of point h (m/s)
    max_acceleration: 0.3         # speeding up and braking (m/s^2); a Pioneer's firmware 0.3
    max_lateral_acceleration: 0.3 # v^2 |curvature| (m/s^2): the speed in corners
    max_angular_speed: 1.0        # v |curvature| (rad/s)
    resolution: 0.05              # longest piece after subdivision (m): a sharp corner's turn
    join_distance: 0.3            # a new path is joined this far past its start's projection (m)
    restart_distance: 0.5         # point h farther from the reference: a new path starts at h (m)
    odom_timeout: 0.5             # no odometry for this long: the reference brakes to rest (s)
    rate: 20.0                    # Hz, on the node clock (sim time with use_sim_time:=true)
    horizon: 1.0                  # s ahead in each message
    horizon_step: 0.05            # s between horizon points
    frame_id: odom                # frame of odometry, paths and reference (no transform)
    # plausibility: an input beyond these is rejected, counted in /diagnostics, logged
    plausible_speed: [3.75, 8.75]
    plausible_acceleration: [10.0, 40.0]
    plausible_velocity_step: [0.25, 0.75]
    plausible_position: 10000.0
