# SMNAC dynamic controller (Rossomando, Soria, Carelli 2013, Eqs. 12-31, 44, 51-55).
# Each SMNAC gain has its range and meaning in SmnacConfig (docs/parameters.md, ros2 param
# describe); a test checks that the values here are its defaults.
# Gains tuned for a Pioneer 2DX at a 0.1 s control period (a real Pioneer's); they hold at
# 0.01-0.02 s too. `smnac sim` reads this file for its defaults, so the offline loop and the
# node run the same controller. Units: m/s for the linear channel, rad/s for the angular one.
smnac_controller:
  ros__parameters:
    nominal_theta: [0.3037, 0.2768, -0.0004018, 0.9835, 0.003818, 1.0725]  # Pioneer 2DX
    lambda: [4.0, 4.0]            # sliding surface S = e + lambda int(e), Eq. 13 (1/s)
    boundary_layer: [0.02, 0.1]   # Phi of Eq. 44
    eta: [0.02, 0.1]              # robust term u_s = -eta sat(S / Phi)
    gamma: [10.0, 5.0, 5.0, 0.5, 0.5]  # gamma1..gamma5: weights, g^, PI gains, centres, spreads
    adaptation: prediction        # composite (Eqs. 51-55 + prediction error), tracking, prediction
    prediction_memory: 60.0       # least squares of the prediction error: memory (s) ...
    prediction_memory_min: 1.0    # ... shortened down to this when the error is large (s)
    prediction_tolerance: [0.002, 0.004]  # prediction error taken as a good fit (m/s^2, rad/s^2)
    prediction_prior: 0.0001       # weight of the start of learning there (s of data)
    prediction_filter: 0.2        # filter on both sides of the prediction regression (s)
    learn_while_off: true         # the prediction term learns while Sw1 is off too
    velocity_noise: [0.0, 0.0]  # odometry noise the learning dead zones are sized for
    dead_zone_sigmas: 1.0         # prediction-error dead zone, in standard deviations of that noise
    tracking_dead_zone: [0.02, 0.1]  # dead zone of the S-driven laws on |S|
    leakage: 0.0                  # sigma-modification of weights and g^ (1/s)
    neurons: 9                    # m of Eq. 26 (a 3 x 3 grid)
    centres: grid                 # grid over the speed limits, or axes (the paper's m = 5)
    spread: 1.0                   # initial zeta, on velocities scaled by the speed limits
    model_prior: true             # f^ = nominal f(x) + network; false: the network alone
    kp0: [1.0, 1.0]               # initial PI gains of Eq. 31
    ki0: [0.5, 0.5]
    g_min: 0.5                    # projection bounds of g^ (Eq. 30 is inverted)
    g_max: 20.0
    weight_max: 50.0
    zeta_min: 0.1
    zeta_max: 10.0
    kp_max: 3.0
    ki_max: 3.0
    integral_limit: [0.5, 1.0]    # anti-windup clamps of int(e) and int(S)
    derivative_time_constant: 0.05  # filter of d x_ref / dt (s); cut-off 3.2 Hz
    max_sample_gap: 0.5           # a longer gap restarts integrals and filter, is not learned
    evidence_authority: false     # the learned f^, g^ act only as far as they predict better
    evidence_window: 10.0         # ... over this window of their prediction errors (s)
    max_linear_acceleration: 0.0  # the base firmware's limit on du/dt (m/s^2); 0: none
    max_angular_acceleration: 0.0  # ... on domega/dt (rad/s^2); 0: none
    transport_delay: 0.0          # command to servos (s; a Pioneer's link ~0.03): the ramp model waits it
    learn_holdoff: 1.0            # nothing learned this long after a gap or restart; PI gains after Sw1 on (s)
    oscillation_guard: 1.0        # command reversals limit to limit (fading over ~5 s) that back off
    guard_hold: 2.0               # ... passing the reference this long (s), then frozen there
    bound_guard: true             # g^ driven to bound_guard_g: back to the nominal start, frozen
    bound_guard_g: 0.5            # ... at this g^ (6.6 x the 2DX's inertia), or g_min if higher
    estimate_acceleration_limits: false  # true: a limit not told (0) is estimated by a bank of ramp models
    linear_acceleration_grid: [1.0, 0.6, 0.45, 0.3, 0.2, 0.15, 0.1]   # its candidates (m/s^2)
    angular_acceleration_grid: [3.0, 2.6, 1.745, 1.2, 0.9, 0.6, 0.4]  # ... (rad/s^2)
    limit_estimate_window: 20.0   # the errors that choose among them, averaged this long (s)
    max_linear_speed: 0.75        # command saturation (m/s)
    max_angular_speed: 1.75       # (rad/s)
    switch_blend_time: 1.0        # Sw1 blends the command over this time (s)
    sw1_initially_on: false
    adapt: true
    state_file: ''                # where save_state writes the learned state (JSON)
    initial_state_file: ''        # learned state to start from
    identification_verdict: ''    # written by smnac identify beside nominal_theta
    accept_unusable_model: false  # start even with a model smnac identify marked unusable
    cmd_vel_stamped: false        # TwistStamped on cmd_vel (Jazzy diff_drive_controller)
    velocity_source: kinematic    # kinematic (paired by stamp); twist, twist_stamped: held
    reference_time_constant: 0.1  # held modes: tau_m of the reference the SMNAC tracks (s)
    odom_timeout: 0.5             # stale odometry: command zero (s)
    reference_timeout: 0.5        # stale velocity reference: command zero (s)
    state_period: 0.01            # smnac_controller/state at most every 10 ms of stamps (0: all)
    max_stamp_lead: 0.5           # input stamped further ahead of the node clock: rejected (s)
    max_stamp_lag: 5.0            # ... further behind it (s); sim time under use_sim_time
    # plausibility: a finite input beyond these is rejected, counted in /diagnostics, logged
    plausible_speed: [3.75, 8.75]           # |u| (m/s), |omega| (rad/s): 5 x the 2DX's limits
    plausible_acceleration: [10.0, 40.0]    # between two odometry messages (m/s^2, rad/s^2)
    plausible_velocity_step: [0.25, 0.75]   # ... plus this change (noise, quantisation)
    plausible_position: 10000.0             # |x|, |y| of a pose or reference point (m)
