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
