# Simulated Pioneer 2DX, Eqs. 1-2 (parameters: De La Cruz & Carelli 2006).
pioneer_sim:
  ros__parameters:
    theta: [0.3037, 0.2768, -0.0004018, 0.9835, 0.003818, 1.0725]
    a: 0.2
    initial_pose: [0.0, 0.0, 0.0]   # x, y, yaw of the axle in odom
    odom_rate: 50.0                 # Hz
    internal_step: 0.005            # RK4 step (s)
    max_linear_speed: 0.75
    max_angular_speed: 1.75
    cmd_timeout: 0.5                # no cmd_vel for this long: the robot stops (s)
    velocity_noise_std: [0.0, 0.0]  # odometry noise on u (m/s) and omega (rad/s)
    delta_r: [0.0, 0.0]             # slip disturbance of Eq. 1 (m/s)
    delta_x: [0.0, 0.0]             # dynamic disturbance of Eq. 2
    load_change_time: -1.0          # < 0: no payload change
    loaded_theta: [0.6074, 0.5536, -0.0004018, 0.9835, 0.003818, 1.0725]
    publish_clock: false
    lockstep: false
