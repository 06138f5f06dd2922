# Kinematic controller of point h, Eq. 4 (gains kx = ky = 0.7 from the paper, Sect. 5).
#   kinematic_controller --ros-args --params-file config/kinematic_controller.yaml
kinematic_controller:
  ros__parameters:
    a: 0.2                  # distance of point h ahead of the axle (m), Pioneer 2DX
    kx: 0.7
    ky: 0.7
    lx: 0.3                 # saturation of the corrective velocity (m/s); not given in the paper
    ly: 0.3
    odom_timeout: 0.5       # no odometry for this long: publish zero velocity references (s)
    reference_timeout: 1.0  # odometry stamp this far past the reference's last point: zero (s)
    horizon_wait: 0.2       # wall s to wait for a horizon that does not reach the stamp yet
    max_stamp_lead: 0.5     # an input stamped further ahead of the node's clock: rejected (s)
    max_stamp_lag: 5.0      # ... further behind it (s); sim time under use_sim_time
    # plausibility: a finite input beyond these is rejected, counted in /diagnostics, logged
    plausible_speed: [3.75, 8.75]           # |u| (m/s), |omega| (rad/s): 5 x the 2DX's limits
    plausible_acceleration: [10.0, 40.0]    # between two odometry messages (m/s^2, rad/s^2)
    plausible_velocity_step: [0.25, 0.75]   # ... plus this change (noise, quantisation)
    plausible_position: 10000.0             # |x|, |y| of a pose or reference point (m)
