# Simulated Pioneer 2DX, Eqs. 1-2 (parameters: De La Cruz & Carelli 2006), or a base that is
# not Eq. 2 (plant: wheelbase, mujoco).
#   pioneer_sim --ros-args --params-file config/pioneer_sim.yaml [-p profile:=pioneer2dx_real]
# Lockstep sim time (the graph runs as fast as it answers, repeatably):
#   -p publish_clock:=true -p lockstep:=true -p cmd_vel_stamped:=true, other nodes use_sim_time:=true
pioneer_sim:
  ros__parameters:
    profile: ideal                  # ideal or pioneer2dx_real (10 Hz, quantised, 30 ms delay)
    # The profile gives the defaults of these; set them here or with -p to override it:
    #   odom_rate (Hz; ideal 50, pioneer2dx_real 10), transport_delay (s; 0 / 0.03),
    #   position_resolution (m; 0 / 0.001), yaw_resolution (rad; 0 / 2 pi / 4096),
    #   linear_velocity_resolution (m/s; 0 / 0.001), angular_velocity_resolution (rad/s)
    plant: model                    # model (Eqs. 1-2 with theta), wheelbase (not Eq. 2:
                                    # PI wheel loops, torque limits, payload; no theta) or
                                    # mujoco (the same in MuJoCo; pip install mujoco)
    theta: [0.3037, 0.2768, -0.0004018, 0.9835, 0.003818, 1.0725]
    a: 0.2
    initial_pose: [0.0, 0.0, 0.0]   # x, y, yaw of the axle in odom
    internal_step: 0.005            # RK4 step (s)
    max_linear_speed: 0.75
    max_angular_speed: 1.75
    cmd_timeout: 0.5                # no cmd_vel for this long: the robot stops (s)
    velocity_noise_std: [0.0, 0.0]  # odometry noise on u (m/s) and omega (rad/s)
    process_noise_std: [0.0, 0.0]   # white acceleration disturbance on u, omega
    delta_r: [0.0, 0.0]             # slip disturbance of Eq. 1 (m/s)
    delta_x: [0.0, 0.0]             # dynamic disturbance of Eq. 2
    load_change_time: -1.0          # < 0: no payload change
    loaded_theta: [0.6074, 0.5536, -0.0004018, 0.9835, 0.003818, 1.0725]
    payload: 0.0                    # wheelbase, mujoco: payload (kg), from the start or ...
    payload_change_time: -1.0       # ... from this time (s); < 0: from the start
    max_linear_accel: 0.0           # firmware setpoint ramp (m/s^2; 0: none; a Pioneer 0.3)
    max_angular_accel: 0.0          # firmware setpoint ramp (rad/s^2; 0: none; Pioneer 1.745)
                                    # (model, wheelbase; mujoco ramps inside: leave them 0)
    # plant mujoco: the fields of MujocoBaseParams of these names (-p mujoco.kp:=1.5)
    mujoco.kp: 1.0                  # wheel PI velocity loop (N m s/rad) ...
    mujoco.ki: 10.0                 # ... and its integral gain (N m/rad)
    mujoco.torque_limit: 0.4        # per wheel motor (N m)
    mujoco.trans_accel: 0.3         # firmware TransAccel (m/s^2)
    mujoco.rot_accel: 1.7453292519943295  # firmware RotAccel (rad/s^2, 100 deg/s^2)
    publish_clock: false            # publish /clock (sim time from 0)
    lockstep: false                 # one control_period per command (needs publish_clock)
    control_period: 0.1             # lockstep step (s)
    lockstep_timeout: 1.0           # lockstep: no command for this long (wall s): step anyway
    cmd_vel_stamped: false          # cmd_vel as TwistStamped (stamps match steps in lockstep)
    seed: 0
    plausible_speed: [3.75, 8.75]   # a cmd_vel beyond |u| (m/s), |omega| (rad/s) is rejected
    odom_frame: odom
    base_frame: base_link
