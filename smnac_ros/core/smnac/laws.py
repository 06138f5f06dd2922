"""
The SMNAC's laws, written once: plain functions over the gains and the state record.

Every equation of the controller is one function here, and nothing else in the package
computes it. The functions are plain Python on floats and numpy arrays, element by element,
so that numba compiles exactly them (:mod:`~smnac_ros.core.smnac.backend`) and, where numba
is absent or the ``python`` backend is asked for, Python runs exactly them: the two backends
are one source. They import nothing but :mod:`math`, :mod:`numpy` and the records' mode
numbers.

A sample (:func:`sample`, :func:`reference_sample`) works on a fresh copy of the committed
state record (:mod:`~smnac_ros.core.smnac.records`), in place: it reads what the last sample
left and writes what this one makes. It answers the new state with :data:`OK`, or a status
saying why the sample is refused; the controller commits the new state only on :data:`OK`, so
a refused sample changes nothing.

The control law (Eq. 28, :func:`control_law`, one channel)::

    e   = x - x_ref                                   (12)
    S   = e + Lambda int(e)                           (13)
    S_D = S - Phi sat(S / Phi)                        (44)
    u   = g^^-1 (-f^(x) - Lambda e - delta^(S) + dx_ref/dt - eta sat(S / Phi))

with ``f^ = f_nom + theta_f xi(x)`` (Eqs. 26, 29; :func:`f_nominal`, :func:`activations`),
``g^ = diag(theta_g)`` (Eq. 30) and ``delta^ = kP S + kI int(S)`` (Eq. 31). Learning:
:func:`predict` (the prediction-error least squares with variable forgetting, a dead zone and
a prior; :func:`forgetting`, :func:`cholesky_solve`), :func:`track` (Eqs. 51-55 with the
leakage) and :func:`project`; :func:`check` is the commit's test of the new state.

References
----------
Rossomando, Soria, Carelli (2013), Sects. 4.2-4.3, Eqs. 12-31, 39, 43-44, 51-55. Slotine, Li,
"Composite adaptive control of robot manipulators", Automatica 25 (1989). Ioannou, Sun,
Robust Adaptive Control (1996), Sects. 4.3.6, 8.5.4. Fortescue, Kershenbaum, Ydstie,
"Implementation of self-tuning regulators with variable forgetting factors", Automatica 17
(1981). Kulhavy, Zarrop, "On a general concept of forgetting", Int. J. Control 58 (1993).

"""

from __future__ import annotations

import math

import numpy as np

from smnac_ros.core.smnac.records import PREDICTION, SmnacOutput, TRACKING

__all__ = ['sample', 'reference_sample', 'derivative', 'control_law', 'predict', 'track',
           'project', 'check', 'activations', 'gradients', 'f_nominal', 'forgetting',
           'filtered_derivative', 'quotient_noise', 'cholesky_solve', 'ramp', 'delayed_ramp',
           'limit_bank', 'relearn', 'authority', 'reversals', 'back_off', 'toward_start',
           'guard_bound', 'start_net', 'model_terms', 'bound_return', 'model_gap', 'band',
           'band_correlation', 'clip', 'LAWS', 'BROKEN', 'BOUND_RETURN', 'CALM_MEAN',
           'SWING_FALL', 'RECENT', 'SWING_AGE', 'SWING_CORR', 'BAND_SLOW', 'BAND_FAST',
           'BAND_MEAN', 'OK', 'SINGULAR', 'STEP', 'COMMAND', 'BOUNDS', 'FINITE', 'DERIVATIVE']

#: how long (s, fading over ten limit_estimate_window) the measured acceleration may be beyond
#: a candidate limit of the bank before that limit is ruled out: the base broke it
BROKEN = 0.5

#: how long the bound guard (:func:`guard_bound`) takes to return what was learned to the
#: nominal start (s)
BOUND_RETURN = 1.0

#: the time constant of the calm mean of what the learned model adds (:func:`model_gap`; s)
CALM_MEAN = 1.0

#: the swing trigger of the bound guard (:func:`guard_bound`, :func:`band`): a g^ that falls
#: below SWING_FALL of its mean over RECENT s, once the SMNAC has learned for SWING_AGE s,
#: while the command and the measured velocity move against each other in the band
#: (:func:`band_correlation` below SWING_CORR)
SWING_FALL = 0.5
RECENT = 1.0
SWING_AGE = 20.0
SWING_CORR = -0.25
#: the band of :func:`band`: what is slower than BAND_SLOW s is taken out, what is faster than
#: BAND_FAST s smoothed away; the correlation's means are over BAND_MEAN s
BAND_SLOW = 1.0
BAND_FAST = 0.15
BAND_MEAN = 2.0

#: what a sample answers: taken, or why not
OK, SINGULAR, STEP, COMMAND, BOUNDS, FINITE, DERIVATIVE = 0, 1, 2, 3, 4, 5, 6


def clip(v, lo, hi):
    """Return ``v`` clipped to ``[lo, hi]`` (a NaN stays a NaN, as with np.clip)."""
    return lo if v < lo else hi if v > hi else v


def f_nominal(g, x0, x1):
    """Return the nominal ``f(x)`` of Eqs. 1-2 at ``x = (x0, x1)`` (zero without the prior)."""
    if not g.model_prior:
        return 0.0, 0.0
    t = g.theta_nom
    return (t[2] * x1 * x1 - t[3] * x0) / t[0], (-t[4] * x0 * x1 - t[5] * x1) / t[1]


def _difference(x0, x1, c, j, scale):
    """Return ``x - c_j`` on velocities scaled by ``scale`` (1 / the speed limits)."""
    return x0 * scale[0] - c[j, 0] * scale[0], x1 * scale[1] - c[j, 1] * scale[1]


def activations(x0, x1, c, zeta, scale, out):
    """
    Write ``xi(x)`` of Eq. 26 into ``out``: ``exp(-zeta_j^2 |x - c_j|^2)``.

    On velocities scaled by ``scale`` (1 / the speed limits), centres ``c`` (m x 2) and
    spreads ``zeta`` (m).
    """
    for j in range(c.shape[0]):
        d0, d1 = _difference(x0, x1, c, j, scale)
        z = zeta[j]
        out[j] = math.exp(-(z * z) * (d0 * d0 + d1 * d1))


def gradients(x0, x1, c, zeta, scale, xi, dxi_dc, dxi_dzeta):
    """Write ``dxi/dc`` (m x 2, on scaled velocities) and ``dxi/dzeta`` of Eq. 39."""
    for j in range(c.shape[0]):
        d0, d1 = _difference(x0, x1, c, j, scale)
        z = zeta[j]
        k = 2.0 * z * z * xi[j]
        dxi_dc[j, 0] = k * d0
        dxi_dc[j, 1] = k * d1
        dxi_dzeta[j] = -2.0 * z * (d0 * d0 + d1 * d1) * xi[j]


def filtered_derivative(value, x, x_prev, dt, tau):
    """
    Return the filtered difference quotient: a first-order low-pass of time constant ``tau``.

    ``value + dt / (tau + dt) ((x - x_prev) / dt - value)``: dx_ref/dt of Eq. 28, and the
    filter of :class:`~smnac_ros.core.filters.FilteredDerivative`.
    """
    k = dt / (tau + dt)
    return value + k * ((x - x_prev) / dt - value)


def control_law(x, x_ref, int_e0, int_S0, dt, lam, phi, eta, int_limit, limit, f_hat, kp, ki,
                dx_ref, g):
    """
    Return Eq. 28 on one channel: ``(u, S, e, S_D, int(e), int(S), free)``.

    ``e = x - x_ref`` (12), ``S = e + Lambda int(e)`` (13) with ``int(e)`` clamped,
    ``S_D = S - Phi sat(S / Phi)`` (44), ``delta^ = kP S + kI int(S)`` (31) with ``int(S)``
    clamped, and ``u = g^^-1 (-f^ - Lambda e - delta^ + dx_ref/dt - eta sat(S / Phi))``
    saturated at ``limit``; ``free``: ``u`` did not saturate (false for a NaN).
    """
    e = x - x_ref
    int_e = clip(int_e0 + e * dt, -int_limit, int_limit)
    S = e + lam * int_e
    sat = clip(S / phi, -1.0, 1.0)
    S_D = S - phi * sat
    int_S = clip(int_S0 + S * dt, -int_limit, int_limit)
    delta_hat = kp * S + ki * int_S
    u = (-f_hat - lam * e - delta_hat + dx_ref - eta * sat) / g
    u_sat = clip(u, -limit, limit)
    return u_sat, S, e, S_D, int_e, int_S, u_sat == u


def forgetting(e, e2, sigma_y, tol, sigmas, beta, dt, memory, memory_min):
    """
    Return ``(eps_D, eps2, lambda)`` of one channel of the prediction error ``e``.

    ``eps_D``: ``e`` outside its dead zone of ``sigmas`` x the noise ``sigma_y``; ``eps2``:
    the mean square error, filtered with ``beta``; ``lambda = exp(-T / memory)``, the memory
    shortened (down to ``memory_min``) as eps2 exceeds what the noise and ``tol`` explain
    (Fortescue, Kershenbaum, Ydstie 1981).
    """
    b = sigmas * sigma_y
    eps_D = e - clip(e, -b, b)
    e2 = e2 + beta * (e * e - e2)
    memory = max(memory / (1.0 + e2 / (sigma_y * sigma_y + tol * tol)), memory_min)
    return eps_D, e2, math.exp(-dt / memory)


def quotient_noise(dt, tau):
    """
    Return ``(alpha, k)``: the regression filter's gain over ``dt`` and the noise factor.

    ``alpha = dt / (tau + dt)`` (``tau``: ``prediction_filter``); a velocity noise ``sigma``
    makes the filtered difference quotient ``(x_k - x_k-1) / T`` noisy by ``sigma k``,
    ``k = alpha / T sqrt(2 / (2 - alpha))``.
    """
    alpha = dt / (tau + dt)
    return alpha, alpha / dt * math.sqrt(2.0 / (2.0 - alpha))


def cholesky_solve(R, rhs, out):
    """
    Write ``R_i^-1 rhs_i`` of both channels into ``out``; False if an ``R_i`` is not definite.

    ``R_i = U^T U`` from the upper triangle of ``R_i`` (symmetric by construction), row by
    row, then the two triangular solves. A pivot that is zero or negative answers False; a NaN
    goes through into ``out``.
    """
    n = R.shape[1]
    up = np.empty((n, n))
    y = np.empty(n)
    for i in range(2):
        for j in range(n):
            for k in range(j, n):
                up[j, k] = R[i, j, k]
        for j in range(n):
            d = up[j, j]
            if d <= 0.0:
                return False
            d = math.sqrt(d)
            up[j, j] = d
            d = 1.0 / d
            for k in range(j + 1, n):
                up[j, k] *= d
            for k in range(j + 1, n):
                u = up[j, k]
                for r in range(k, n):
                    up[k, r] -= u * up[j, r]
        for j in range(n):  # U^T y = rhs_i
            y[j] = rhs[i, j]
        for j in range(n):
            v = y[j] / up[j, j]
            y[j] = v
            for r in range(j + 1, n):
                y[r] -= up[j, r] * v
        for j in range(n - 1, -1, -1):  # U x = y
            s = y[j]
            for k in range(j + 1, n):
                s -= up[j, k] * out[i, k]
            out[i, j] = s / up[j, j]
    return True


def ramp(u_set, u, accel, dt):
    """
    Return the firmware's setpoint ramp over ``dt``: ``(mean, end, limited)``.

    A base whose firmware limits its acceleration to ``accel`` moves its setpoint ``u_set``
    towards the command ``u`` at that rate: it ends at ``end``, averages ``mean`` over the
    interval (what the base executed), and ``limited`` says the limit held it back (the
    command was not reached within ``dt``). ``accel`` 0: no limit (the command at once).
    """
    if accel == 0.0:
        return u, u, False
    d = u - u_set
    step = accel * dt
    if abs(d) > step:
        s = step if d > 0.0 else -step
        return u_set + 0.5 * s, u_set + s, True
    return u - d * abs(d) / (2.0 * step), u, False


def delayed_ramp(u_set, u_before, u, accel, dt, delay):
    """
    Return :func:`ramp` over ``dt`` for a command that reaches the servos ``delay`` late.

    For the first ``min(delay, dt)`` of the interval the setpoint still moves towards the
    command before, ``u_before``, then towards ``u``: ``(mean, end, limited)``, the mean over
    the whole interval, ``limited`` if either part was held back. ``delay`` 0 is :func:`ramp`.
    """
    if delay <= 0.0:
        return ramp(u_set, u, accel, dt)
    d = min(delay, dt)
    mean_a, end_a, held_a = ramp(u_set, u_before, accel, d)
    if d >= dt:
        return mean_a, end_a, held_a
    mean_b, end_b, held_b = ramp(end_a, u, accel, dt - d)
    return (d * mean_a + (dt - d) * mean_b) / dt, end_b, held_a or held_b


def limit_bank(g, o, dt, x0, x1, ua0, ua1, judge):
    """
    One step of the bank of ramp models that estimates the acceleration limits online.

    For each channel ``i`` and candidate ``c`` (0: no limit, then ``linear_acceleration_grid``
    or ``angular_acceleration_grid``, largest first) the candidate's setpoint ramps towards
    the applied command ``ua`` at its limit (:func:`ramp`), and a least squares with the
    forgetting of ``prediction_memory`` fits the measured acceleration to the mean setpoint
    over the interval, ``m_c``::

        (x_k - x_k-1) / T = th0 + th1 (x_k + x_k-1) / 2 + th2 m_c

    (a first-order base behind that ramp), both sides through the regression's filter
    (``prediction_filter``). Each candidate's a priori error has its mean square ``e2_c``
    over ``limit_estimate_window``; once the bank has judged that long, the estimate is no
    limit unless the best ``e2_c`` plus the squared ``prediction_tolerance`` is a tenth below
    no limit's, and then the largest limit whose ``e2_c`` is within 5 % of the best; the
    estimate in force stays while its ``e2_c`` is within 5 % of the best (it does not wander
    among candidates that predict alike). A candidate the base broke is no limit: its
    filtered measured acceleration beyond the candidate's limit by four times the best RMS
    error, for :data:`BROKEN` s (fading over ten windows). A new estimate restarts the
    channel's prediction least squares (:func:`relearn`). Returns ``(m0, held0, m1, held1)``:
    the mean setpoint of the chosen candidate over the interval, and whether its ramp held the
    setpoint back. Without ``judge`` (the hold-off after a first sample or a gap) only the
    filters and the ramps run.
    """
    k = o.bank_set.shape[1]
    grids = (g.linear_acceleration_grid, g.angular_acceleration_grid)
    xs = (x0, x1)
    xp = o.x_prev
    lim = g.limit
    ua = (clip(ua0, -lim[0], lim[0]), clip(ua1, -lim[1], lim[1]))
    ua_before = (clip(o.ua_prev[0], -lim[0], lim[0]), clip(o.ua_prev[1], -lim[1], lim[1]))
    means = np.empty((2, k))
    helds = np.empty((2, k))
    for i in range(2):
        for c in range(k):
            a = 0.0 if c == 0 else grids[i][c - 1]
            mean, end, held = delayed_ramp(o.bank_set[i, c], ua_before[i], ua[i], a, dt,
                                           g.transport_delay)
            o.bank_set[i, c] = end
            means[i, c] = mean
            helds[i, c] = 1.0 if held else 0.0
    alpha = quotient_noise(dt, g.prediction_filter)[0]
    if not o.bank_ready:
        for i in range(2):
            o.bank_y[i] = (xs[i] - xp[i]) / dt
            o.bank_x[i] = 0.5 * (xs[i] + xp[i])
            for c in range(k):
                o.bank_m[i, c] = means[i, c]
        o.bank_ready = True
    else:
        for i in range(2):
            o.bank_y[i] += alpha * ((xs[i] - xp[i]) / dt - o.bank_y[i])
            o.bank_x[i] += alpha * (0.5 * (xs[i] + xp[i]) - o.bank_x[i])
            for c in range(k):
                o.bank_m[i, c] += alpha * (means[i, c] - o.bank_m[i, c])
        if judge:
            lam = math.exp(-dt / g.prediction_memory)
            rho = g.prediction_prior / dt
            beta = dt / (g.limit_estimate_window + dt)
            phi = np.empty(3)
            th = np.empty((2, 3))
            # how long the measured acceleration was beyond each candidate's limit (by four
            # times the best candidate's RMS error), fading over ten windows
            fade = math.exp(-dt / (10.0 * g.limit_estimate_window))
            for i in range(2):
                best = o.bank_e2[i, 0]
                for c in range(1, k):
                    best = min(best, o.bank_e2[i, c])
                beyond = abs(o.bank_y[i]) - 4.0 * math.sqrt(best)
                for c in range(1, k):
                    over = dt if beyond > grids[i][c - 1] else 0.0
                    o.bank_over[i, c] = fade * o.bank_over[i, c] + over
            for c in range(k):
                for i in range(2):
                    phi[0], phi[1], phi[2] = 1.0, o.bank_x[i], o.bank_m[i, c]
                    y = o.bank_y[i]
                    R, r, p = o.bank_R[i, c], o.bank_r[i, c], o.bank_th[i, c]
                    e = y - (p[0] + p[1] * phi[1] + p[2] * phi[2])
                    o.bank_e2[i, c] += beta * (e * e - o.bank_e2[i, c])
                    for j in range(3):
                        for q in range(3):
                            R[j, q] = lam * R[j, q] + phi[j] * phi[q]
                        R[j, j] += (1.0 - lam) * rho
                        r[j] = lam * r[j] + phi[j] * y
                if cholesky_solve(o.bank_R[:, c], o.bank_r[:, c], th):
                    for i in range(2):
                        for j in range(3):
                            o.bank_th[i, c, j] = th[i, j]
            o.bank_time += dt
    pick = (0, 0)
    if o.bank_time >= g.limit_estimate_window:
        chosen = [0, 0]
        for i in range(2):
            # a limit the base broke (beyond it for BROKEN s) is not its limit
            e2 = np.empty(k)
            for c in range(k):
                e2[c] = math.inf if c > 0 and o.bank_over[i, c] > BROKEN else o.bank_e2[i, c]
            best = e2[0]
            for c in range(1, k):
                best = min(best, e2[c])
            # a limit only where it predicts clearly better than none (by a tenth, beyond the
            # tolerance), then the largest within 5 % of the best
            t2 = g.prediction_tolerance[i] * g.prediction_tolerance[i]
            c = 0
            if best + t2 < 0.9 * (e2[0] + t2):
                while e2[c] > 1.05 * best:
                    c += 1
            old = o.accel_hat[i]
            # the estimate stays while it is still within 5 % of the best
            for q in range(1, k):
                if grids[i][q - 1] == old and c != 0 and e2[q] <= 1.05 * best:
                    c = q
            chosen[i] = c
            a = 0.0 if c == 0 else grids[i][c - 1]
            if a != 0.0 and a != old:  # a new limit: what was learned took the base to
                relearn(g, o, i, dt)  # follow commands it did not
            o.accel_hat[i] = a
        pick = (chosen[0], chosen[1])
    return (means[0, pick[0]], helds[0, pick[0]] != 0.0, means[1, pick[1]],
            helds[1, pick[1]] != 0.0)


def relearn(g, o, i, dt):
    """
    Restart channel ``i``'s prediction least squares from the nominal start ``p0``.

    ``theta_f,i`` and ``g_i`` return to ``p0``, the information ``R_i`` to its prior
    ``prediction_prior / T I``; the PI gains and the integrals stay. A new estimate of the
    base's acceleration limit calls it: what was learned before took the setpoint of another
    limit (or none) for what the base executed. The estimate then limits the command's rate
    (:func:`_sample`), so the return to ``p0`` moves the command no faster than the base.
    """
    if not o.has_R:
        return
    n = o.p0.shape[1]
    rho = g.prediction_prior / dt
    for j in range(n - 1):
        o.theta_f[i, j] = o.p0[i, j]
    o.theta_g[i] = o.p0[i, n - 1]
    for j in range(n):
        for q in range(n):
            o.R[i, j, q] = rho if j == q else 0.0


def authority(e2, e2_start, floor):
    """
    Return the weight of what was learned against the start, from the evidence (0 to 1).

    ``e2`` and ``e2_start``: the mean square prediction errors of the learned model and of the
    start p0 (the nominal model) on the same regression, over ``evidence_window``; ``floor``:
    the part of both that the odometry's noise explains (no model predicts better). The
    learned model has full authority where its error beyond the floor is a small part of the
    start's, none where it explains the data no better: ``1 - (e2 - floor) / (e2_start -
    floor)``, within [0, 1]; where the start explains everything but the noise, the learned
    model has none unless it does as well.
    """
    a = max(e2 - floor, 0.0)
    b = e2_start - floor
    if not b > 0.0:
        return 1.0 if a == 0.0 and e2_start > 0.0 else 0.0
    return clip(1.0 - a / b, 0.0, 1.0)


def reversals(n, last, last_ref, u, xr, limit, near, dt):
    """
    Return ``(n, last, last_ref)``: the full-scale reversals of a command ``u``, over ``dt``.

    ``n`` counts the times the command went from one speed limit ``limit`` to the other
    (within 90 % of each), fading with a time constant of 5 s; ``last`` is the sign of its last
    time at a limit, fading the same way (0: none), ``last_ref`` the reference ``xr`` then. A
    time at the other limit is a reversal while ``|last|`` is above one half (the last limit
    within about 3.5 s: a swing, not two manoeuvres), where the reference is not ``near`` one
    (a path that asks for the limit is no oscillation) and has not itself moved that way by a
    tenth of the limit since (a teleop key that reverses, a turn in place to the other side:
    asked for).
    """
    fade = 1.0 - dt / (5.0 + dt)
    n = n * fade
    last = last * fade
    if abs(u) >= 0.9 * limit and not near:
        s = 1.0 if u > 0.0 else -1.0
        if last * s < -0.5 and (xr - last_ref) * s < 0.1 * limit:
            n += 1.0
        last = s
        last_ref = xr
    return n, last, last_ref


def back_off(g, o, i):
    """
    Back channel ``i`` off: drop what it learned, pass the reference, learn no more.

    ``theta_f,i`` and ``g_i`` return to the nominal start ``p0``, the PI gains to kp0, ki0,
    the integrals to zero; for ``guard_hold`` the command is the reference (as kinematic
    control alone), then the SMNAC blends back in, frozen on that channel until reset.
    """
    toward_start(g, o, i, 1.0)
    o.int_e[i] = 0.0
    o.int_S[i] = 0.0
    o.reversals[i] = 0.0
    o.last_limit[i] = 0.0
    o.hold[i] = g.guard_hold
    o.latched[i] = 1.0
    o.backoffs[i] += 1.0


def toward_start(g, o, i, a):
    """
    Move channel ``i``'s ``theta_f``, g^ and PI gains the share ``a`` of the way to the start.

    The start: ``p0`` (the nominal model) and kp0, ki0; ``a >= 1`` puts them onto it exactly.
    """
    p0, theta_f = o.p0, o.theta_f
    m = theta_f.shape[1]
    if a >= 1.0:
        for j in range(m):
            theta_f[i, j] = p0[i, j]
        o.theta_g[i] = p0[i, m]
        o.kp[i] = g.kp0[i]
        o.ki[i] = g.ki0[i]
        return
    for j in range(m):
        theta_f[i, j] += a * (p0[i, j] - theta_f[i, j])
    o.theta_g[i] += a * (p0[i, m] - o.theta_g[i])
    o.kp[i] += a * (g.kp0[i] - o.kp[i])
    o.ki[i] += a * (g.ki0[i] - o.ki[i])


def guard_bound(g, o, err):
    """
    Freeze both channels and return them to the start when the data drive a g^ down.

    Called after a step of :func:`predict` that learned (``err``, the errors outside the
    dead zone) and its projection, where the SMNAC knows no acceleration limit of the base
    (none told, none estimated). A g^ at ``guard_g`` (``bound_guard_g``, or ``g_min`` if
    higher) says the data ask for a base far less responsive than the model, as a base whose
    firmware ramps its setpoint seems (Eq. 2 cannot explain the ramp: the measured
    acceleration stays small as the command steps, and the least squares reads that as a
    small g; the larger commands of a smaller g^, its gain on the odometry's noise too, are
    clipped more, and the loop ends in a limit cycle). Both channels learn no more until
    reset and return to the nominal start over :data:`BOUND_RETURN` s (:func:`bound_return`):
    from then on the SMNAC is its frozen twin. Where the limits are told or estimated, the
    ramp model answers the same drift, and a g^ that low may be the truth (the P-only MuJoCo
    base with a payload).

    The swing trigger fires the guard sooner, on a swing: a g^ below :data:`SWING_FALL` of
    its mean over the last :data:`RECENT` s (``g_recent``), once the SMNAC has learned for
    :data:`SWING_AGE` s, while the command and the measured velocity move against each other
    (:func:`band_correlation` below :data:`SWING_CORR`). A payload takes g^ down as fast, but
    the base then follows the command (a first-order robot lags it by less than a quarter
    period); in a swing against a rate-limited base, or one the command's gain on the
    odometry's noise drives, the velocity moves against it, and those data are no evidence
    of a heavier robot. The swing is under way then, and a return through blends of the two
    models keeps it going: both channels back off (:func:`back_off`: the reference passes for
    ``guard_hold``, then the nominal model, frozen until reset). ``swing_hits`` counts them.
    """
    if not g.bound_guard or g.estimate_acceleration_limits or g.max_linear_acceleration > 0.0 \
            or g.max_angular_acceleration > 0.0:
        return
    hit = swing = False
    for i in range(2):
        if err[i] == 0.0 or o.latched[i] != 0.0:
            continue
        if o.theta_g[i] <= g.guard_g:
            hit = True
        elif o.learned_for >= SWING_AGE and o.theta_g[i] < SWING_FALL * o.g_recent[i] \
                and band_correlation(o, i) < SWING_CORR:
            swing = True
    if not (hit or swing):
        return
    o.bound_hits += 1.0
    if not hit:  # a swing under way: back off, as the oscillation guard does
        o.swing_hits += 1.0
        back_off(g, o, 0)
        back_off(g, o, 1)
        return
    for i in range(2):
        o.latched[i] = 1.0
        o.backoffs[i] += 1.0
    o.bound_return = BOUND_RETURN
    o.return_left = 1.0


def start_net(o, i, xi):
    """Return the network's part of f^ at the start of learning ``p0`` (channel ``i``)."""
    p0 = o.p0
    net0 = 0.0
    for j in range(xi.shape[0]):
        net0 += p0[i, j] * xi[j]
    return net0


def model_terms(g, o, i, xi, floor):
    """
    Return channel ``i``'s learned model as the command uses it: ``(net, g^)``.

    ``net`` is the network's part of f^ (f^ = the nominal f + ``net``, Eq. 26). Under
    ``evidence_authority`` both are the start's plus the evidence's share (:func:`authority`,
    ``floor`` the odometry noise's part of the errors) of what was learned beyond it.
    """
    theta_f, p0 = o.theta_f, o.p0
    m = theta_f.shape[1]
    net = 0.0
    for j in range(m):
        net += theta_f[i, j] * xi[j]
    g_i = o.theta_g[i]
    if g.evidence_authority and g.mode != TRACKING:
        w = authority(o.eps2_learned[i], o.eps2_start[i], floor)
        net0 = start_net(o, i, xi)
        net = net0 + w * (net - net0)
        g_i = p0[i, m] + w * (g_i - p0[i, m])
    return net, g_i


def bound_return(g, o, dt, control):
    """
    Move what was learned towards the start over ``dt``, after :func:`guard_bound`.

    ``theta_f``, g^ and the PI gains go a share ``dt / tau`` of the way to ``p0``, kp0, ki0
    (``tau`` a third of :data:`BOUND_RETURN`), and onto them when the return ends;
    ``return_left`` is the share of the way still to go.

    The transfer is bumpless: under ``control``, ``int(S)`` takes up what each step changes
    in Eq. 28's ``g^ u = -f^ - kP S - kI int(S) + ...``: the share of the way moved times
    ``gap_mean``, what the learned model added to the start's ``f + g u`` on the calm
    samples before the guard fired (:func:`model_gap`), and the change of ``kP S``; clamped
    at ``integral_limit``. The integral then holds the part of the base's needs that the
    learned model had explained and the start does not (a payload's droop): without it the
    integral winds up from where the learned model left it, and the base falls behind while
    it does (14 mm 2 s after the hit on the P-only MuJoCo base with a payload, against 1 mm
    for the frozen twin). Where the start explains the base as well (the soft PI base's
    drift), the gap is small and so is what the integral takes up. Not at the hit itself:
    the runaway has swung the command, the velocities and g^ there.
    """
    o.bound_return = max(o.bound_return - dt, 0.0)
    a = 1.0 if o.bound_return <= 0.0 else dt / (BOUND_RETURN / 3.0)
    moved = o.return_left * a
    o.return_left -= moved
    for i in range(2):
        kp_was, ki_was = o.kp[i], o.ki[i]
        toward_start(g, o, i, a)
        if control and o.ki[i] > 0.0:
            d = -moved * o.gap_mean[i] + (o.kp[i] - kp_was) * o.S[i]
            il = g.integral_limit[i]
            o.int_S[i] = clip((ki_was * o.int_S[i] - d) / o.ki[i], -il, il)


def model_gap(g, o, dt, xi, floor):
    """
    Move ``gap_mean`` towards what the learned model adds to the start at this sample.

    The gap is ``(net - net0) + (g^ - g0) u``: the learned model's ``f + g u`` (as the
    command uses it, :func:`model_terms`, ``xi`` this sample's activations, ``floor`` the
    noise's part of the prediction errors) less the start's (``p0``) at this sample's
    command ``u_prev``. First order over :data:`CALM_MEAN` s, from calm samples only: a
    command that saturated or was shaped, or a surface ``|S|`` beyond the boundary layer
    (a swing, the start of a runaway), leaves the mean where it was, and so does a channel
    that backed off or a return under way (the gap is what was learned before it). At a
    first sample or after a gap (``dt`` 0) the mean restarts at this sample's gap.
    :func:`bound_return` keeps the command there.
    """
    if o.bound_return > 0.0 or o.latched[0] != 0.0 or o.latched[1] != 0.0:
        return
    a = dt / (CALM_MEAN + dt)
    m = xi.shape[0]
    for i in range(2):
        net, g_i = model_terms(g, o, i, xi, floor[i])
        gap = (net - start_net(o, i, xi)) + (g_i - o.p0[i, m]) * o.u_prev[i]
        if dt == 0.0:
            o.gap_mean[i] = gap
        elif not o.saturated and abs(o.S[i]) <= g.boundary_layer[i]:
            o.gap_mean[i] += a * (gap - o.gap_mean[i])


def band(o, dt, x0, x1, learn):
    """
    Update the band-passed command and velocity, their moments, ``g_recent`` and the time learned.

    Called at the end of each sample with the new command ``u_prev`` and the measured ``x``.
    Per channel each signal ``s`` (the command, the velocity) loses its mean over
    :data:`BAND_SLOW` s (a first-order filter ``s_slow``) and the rest is smoothed over
    :data:`BAND_FAST` s: ``b = lowpass(s - s_slow)``, the band of a swing (about 0.2-1 Hz),
    without the path's slow changes and the odometry's sample-to-sample noise. The means of
    ``b_u b_x``, ``b_u^2`` and ``b_x^2`` over :data:`BAND_MEAN` s make
    :func:`band_correlation`; ``g_recent`` is g^ over :data:`RECENT` s (both first order).
    ``learned_for`` grows by ``dt`` on a sample that ``learn``-ed. At a first sample or after a
    gap (``dt`` 0) the filters start at this sample, ``g_recent`` at g^.
    """
    bf, bm = o.band_f, o.band_m
    u = o.u_prev
    if dt <= 0.0:
        for i in range(2):
            bf[i, 0], bf[i, 1] = u[i], 0.0
            bf[i, 2], bf[i, 3] = (x0 if i == 0 else x1), 0.0
            o.g_recent[i] = o.theta_g[i]
        return
    a_slow, a_fast = dt / (BAND_SLOW + dt), dt / (BAND_FAST + dt)
    a_mean, a_g = dt / (BAND_MEAN + dt), dt / (RECENT + dt)
    for i in range(2):
        x = x0 if i == 0 else x1
        bf[i, 0] += a_slow * (u[i] - bf[i, 0])
        bf[i, 1] += a_fast * ((u[i] - bf[i, 0]) - bf[i, 1])
        bf[i, 2] += a_slow * (x - bf[i, 2])
        bf[i, 3] += a_fast * ((x - bf[i, 2]) - bf[i, 3])
        bu, bx = bf[i, 1], bf[i, 3]
        bm[i, 0] += a_mean * (bu * bx - bm[i, 0])
        bm[i, 1] += a_mean * (bu * bu - bm[i, 1])
        bm[i, 2] += a_mean * (bx * bx - bm[i, 2])
        o.g_recent[i] += a_g * (o.theta_g[i] - o.g_recent[i])
    if learn:
        o.learned_for += dt


def band_correlation(o, i):
    """
    Return the correlation of channel ``i``'s command and velocity in the band (:func:`band`).

    ``mean(b_u b_x) / sqrt(mean(b_u^2) mean(b_x^2))`` over :data:`BAND_MEAN` s, in [-1, 1];
    0 while either is still zero. Near +1 the base follows the command (a first-order robot,
    its lag below a quarter period of the band); below 0 they move against each other: the
    command swings against a base that lags it by more (a rate limit), or answers the
    odometry's noise.
    """
    bm = o.band_m
    den = bm[i, 1] * bm[i, 2]
    if den <= 0.0:
        return 0.0
    return clip(bm[i, 0] / math.sqrt(den), -1.0, 1.0)  # the last bit of rounding


def derivative(g, o, t, xr0, xr1):
    """
    Advance the dx_ref/dt filter to the reference ``x_ref`` at ``t``; return ``(status, dt)``.

    ``dt`` is 0 for a first sample or after a gap longer than ``max_gap`` (the filter restarts
    from a zero derivative); :data:`DERIVATIVE` if the filtered derivative would not be finite.
    """
    t_prev = o.t_prev
    dt = 0.0 if math.isnan(t_prev) else t - t_prev
    dx = o.dx_ref
    if math.isnan(t_prev) or dt > g.max_sample_gap:
        dt = 0.0
        dx[0] = 0.0
        dx[1] = 0.0
    else:
        xp = o.x_ref_prev
        d0 = filtered_derivative(dx[0], xr0, xp[0], dt, g.derivative_time_constant)
        d1 = filtered_derivative(dx[1], xr1, xp[1], dt, g.derivative_time_constant)
        if not (math.isfinite(d0) and math.isfinite(d1)):
            return DERIVATIVE, dt
        dx[0] = d0
        dx[1] = d1
    o.x_ref_prev[0] = xr0
    o.x_ref_prev[1] = xr1
    return OK, dt


def _engage(g, o):
    """
    Apply a pending engagement (Sw1 on): the integrals restart, the last command is given.

    From the second engagement on, the PI gains (Eq. 53) then wait ``learn_holdoff`` before
    they adapt: the transient of a switch back is no evidence for larger gains (they only
    grow), and repeated switching would wind them up to their bounds.
    """
    if o.engaging:
        if o.engaged != 0.0:
            o.pi_holdoff = g.learn_holdoff
        o.engaged = 1.0
        o.u_prev[0] = o.engage_u[0]
        o.u_prev[1] = o.engage_u[1]
        for i in range(2):
            o.int_e[i] = 0.0
            o.int_S[i] = 0.0
        o.engaging = False


def predict(g, o, dt, x0, x1, xi, fn0, fn1, ua0, ua1, teach=True, judge=True):
    """
    One step of the prediction-error least squares; answer :data:`OK` or why not.

    Over the interval that ends at ``x`` (activations ``xi``, nominal ``f(x) = fn``) with the
    command ``ua`` applied: ``y = (x_k - x_k-1) / T - mean f_nom = theta_f xi + g u`` (the
    trapezoidal means), both sides through the first-order filter of ``filter_tau``. With
    ``phi_i = (xi_f, u_f,i)`` and the error ``eps_i = y_f,i - theta_f,i xi_f - g_i u_f,i``
    outside a dead zone sized from ``noise``, ``p_i = (theta_f,i, g_i)`` is the least-squares
    fit with forgetting ``lambda`` (:func:`forgetting`) and a prior ``R0 = prior / T I``
    (stabilised forgetting: the information never falls below R0), recursively::

        R_i   = lambda R_i + phi_i phi_i^T + (1 - lambda) R0
        p_i  += R_i^-1 (phi_i eps_D,i + (1 - lambda) R0 (p0_i - p_i))

    then projected onto the bounds of the weights and of g^. The first sample of the
    regression only starts its filter (from that one sample's raw difference quotient, whose
    noise is about ``1 / alpha`` times the filtered one's); without ``judge`` (the hold-off
    after a first sample or a gap: the filter's start has not faded yet) only the filters
    run, not the error estimate of the variable forgetting; without ``teach`` (the
    base's acceleration limit held its setpoint back over the interval) the filters and that
    estimate run and nothing is learned.
    :data:`SINGULAR` / :data:`STEP`: the least squares cannot take the sample (an ``R_i`` not
    positive definite, a step not finite).
    """
    m = xi.shape[0]
    n = m + 1
    x_prev, f_prev = o.x_prev, o.f_nom_prev
    y0 = (x0 - x_prev[0]) / dt - 0.5 * (f_prev[0] + fn0)
    y1 = (x1 - x_prev[1]) / dt - 0.5 * (f_prev[1] + fn1)
    lim = g.limit
    u0 = clip(ua0, -lim[0], lim[0])
    u1 = clip(ua1, -lim[1], lim[1])
    yf, uf, rxi, xi_prev = o.reg_y, o.reg_u, o.reg_xi, o.xi_prev
    if not o.reg_ready:
        yf[0], yf[1], uf[0], uf[1] = y0, y1, u0, u1
        for j in range(m):
            rxi[j] = 0.5 * (xi_prev[j] + xi[j])
        o.reg_ready = True
        return OK
    alpha, noise = quotient_noise(dt, g.prediction_filter)
    yf[0] = yf[0] + alpha * (y0 - yf[0])
    yf[1] = yf[1] + alpha * (y1 - yf[1])
    keep, half = 1.0 - alpha, 0.5 * alpha
    for j in range(m):
        rxi[j] = keep * rxi[j] + half * (xi_prev[j] + xi[j])
    uf[0] = uf[0] + alpha * (u0 - uf[0])
    uf[1] = uf[1] + alpha * (u1 - uf[1])
    if not judge:
        return OK
    theta_f, theta_g = o.theta_f, o.theta_g
    net0 = net1 = 0.0
    for j in range(m):
        net0 += theta_f[0, j] * rxi[j]
        net1 += theta_f[1, j] * rxi[j]
    beta = dt / (1.0 + dt)
    rho = g.prediction_prior / dt
    e2, sigma, tol = o.eps2, g.velocity_noise, g.prediction_tolerance
    memory, memory_min, sigmas = g.prediction_memory, g.prediction_memory_min, g.dead_zone_sigmas
    eD0, e2[0], lam0 = forgetting(yf[0] - (net0 + theta_g[0] * uf[0]), e2[0], sigma[0] * noise,
                                  tol[0], sigmas, beta, dt, memory, memory_min)
    eD1, e2[1], lam1 = forgetting(yf[1] - (net1 + theta_g[1] * uf[1]), e2[1], sigma[1] * noise,
                                  tol[1], sigmas, beta, dt, memory, memory_min)
    # the evidence for what was learned: the same errors of the learned model and of the start
    # p0 (the nominal model), their mean squares over evidence_window
    p0, e2n, e2l = o.p0, o.eps2_start, o.eps2_learned
    beta_e = dt / (g.evidence_window + dt)
    for i in range(2 if g.evidence_authority else 0):
        net = 0.0
        for j in range(m):
            net += p0[i, j] * rxi[j]
        e = yf[i] - (net + p0[i, m] * uf[i])
        e2n[i] = e2n[i] + beta_e * (e * e - e2n[i])
        e = yf[i] - ((net0 if i == 0 else net1) + theta_g[i] * uf[i])
        e2l[i] = e2l[i] + beta_e * (e * e - e2l[i])
    if not teach:
        return OK
    if o.latched[0] != 0.0:  # a channel the oscillation guard backed off learns no more
        eD0 = 0.0
    if o.latched[1] != 0.0:
        eD1 = 0.0
    R = o.R
    if not o.has_R:  # the prior R0 = rho I at the start of learning
        for i in range(2):
            for j in range(n):
                for k in range(n):
                    R[i, j, k] = rho if j == k else 0.0
        o.has_R = True
    if eD0 == 0.0 and eD1 == 0.0:  # inside its dead zone a channel keeps p_i and R_i
        return OK
    p = np.empty((2, n))
    phi = np.empty((2, n))
    for i in range(2):
        for j in range(m):
            p[i, j] = theta_f[i, j]
            phi[i, j] = rxi[j]
        p[i, m] = theta_g[i]
    phi[0, m], phi[1, m] = uf[0], uf[1]
    lam = (lam0, lam1)
    prior = ((1.0 - lam0) * rho, (1.0 - lam1) * rho)
    err = (eD0, eD1)
    R_new = np.empty((2, n, n))
    rhs = np.empty((2, n))
    for i in range(2):
        for j in range(n):
            for k in range(n):
                R_new[i, j, k] = lam[i] * R[i, j, k] + phi[i, j] * phi[i, k]
            R_new[i, j, j] += prior[i]
            rhs[i, j] = phi[i, j] * err[i] + prior[i] * (p0[i, j] - p[i, j])
    step = np.empty((2, n))
    if not cholesky_solve(R_new, rhs, step):
        return SINGULAR
    for i in range(2):
        for j in range(n):
            if not math.isfinite(step[i, j]):  # the projection would hide it
                return STEP
    for i in range(2):
        if err[i] != 0.0:
            for j in range(n):
                for k in range(n):
                    R[i, j, k] = R_new[i, j, k]
            for j in range(m):
                theta_f[i, j] = p[i, j] + step[i, j]
            theta_g[i] = p[i, m] + step[i, m]
    project(g, o, False)
    guard_bound(g, o, err)
    return OK


def track(g, o, dt, x0, x1, S, S_D, int_S, xi, ua0, ua1, saturated):
    """
    Eqs. 51-55 over ``dt``, the leakage, then the projection (:func:`project`).

    The PI gains (Eq. 53) grow with ``S_D``, the boundary layer's part of ``S``, while the
    command does not saturate. Under ``tracking`` and ``composite`` adaptation the weights and
    g^ (Eqs. 51-52) and the centres and spreads (Eqs. 54-55) learn from ``S`` outside the dead
    zone ``dead_zone_S`` (``S_L``), g^ with the command ``ua`` applied over the last interval;
    nothing S-driven is learned while the command saturates. The leakage pulls the weights and
    g^ towards ``p0`` on every adapted sample::

        dtheta_f = gamma1 S_L xi^T            (51)
        dg^      = gamma2 S_L u               (52)
        dkP      = gamma3 S_D S,  dkI = gamma3 S_D int(S)       (53)
        dc_j     = gamma4 (sum_i S_L,i theta_f,ij) dxi_j/dc_j   (54)
        dzeta_j  = gamma5 (sum_i S_L,i theta_f,ij) dxi_j/dzeta_j (55)
    """
    gamma = g.gamma
    sigma = g.leakage
    s_driven = g.mode != PREDICTION and not saturated
    full = s_driven or sigma != 0.0
    kp, ki = o.kp, o.ki
    if not saturated and not (S_D[0] == 0.0 and S_D[1] == 0.0 and not full and kp[0] > 0.0
                              and kp[1] > 0.0 and ki[0] > 0.0 and ki[1] > 0.0):
        # (inside the boundary layer the PI gains add zero: gain + 0.0 is the gain when > 0)
        g3 = gamma[2]
        for i in range(2):
            if o.latched[i] != 0.0 or o.pi_holdoff > 1e-9:  # backed off, or just switched on
                continue
            kp[i] = kp[i] + dt * g3 * S_D[i] * S[i]
            ki[i] = ki[i] + dt * g3 * S_D[i] * int_S[i]
            if not full:
                kp[i] = clip(kp[i], 0.0, g.kp_max)
                ki[i] = clip(ki[i], 0.0, g.ki_max)
    theta_f, theta_g, c, zeta = o.theta_f, o.theta_g, o.c, o.zeta
    m = zeta.shape[0]
    if s_driven:
        dz = g.tracking_dead_zone
        SL0 = 0.0 if o.latched[0] != 0.0 else S[0] - clip(S[0], -dz[0], dz[0])
        SL1 = 0.0 if o.latched[1] != 0.0 else S[1] - clip(S[1], -dz[1], dz[1])
        dxi_dc = np.empty((m, 2))
        dxi_dzeta = np.empty(m)
        scale = g.scale
        gradients(x0, x1, c, zeta, scale, xi, dxi_dc, dxi_dzeta)
        k1, k2, k4, k5 = dt * gamma[0], dt * gamma[1], dt * gamma[3], dt * gamma[4]
        for j in range(m):
            s = theta_f[0, j] * SL0 + theta_f[1, j] * SL1  # sum_i S_L,i theta_f,ij
            theta_f[0, j] = theta_f[0, j] + k1 * (SL0 * xi[j])
            theta_f[1, j] = theta_f[1, j] + k1 * (SL1 * xi[j])
            c[j, 0] = c[j, 0] + k4 * s * dxi_dc[j, 0] * scale[0]
            c[j, 1] = c[j, 1] + k4 * s * dxi_dc[j, 1] * scale[1]
            zeta[j] = zeta[j] + k5 * s * dxi_dzeta[j]
        theta_g[0] = theta_g[0] + k2 * SL0 * ua0
        theta_g[1] = theta_g[1] + k2 * SL1 * ua1
    if sigma != 0.0:
        ks = dt * sigma
        p0 = o.p0
        for i in range(2):
            for j in range(m):
                theta_f[i, j] = theta_f[i, j] - ks * (theta_f[i, j] - p0[i, j])
            theta_g[i] = theta_g[i] - ks * (theta_g[i] - p0[i, m])
    if full:
        project(g, o, True)


def project(g, o, everything):
    """
    Project the learned quantities onto their bounds, in place.

    g^ into [g_min, g_max] and the weights into [-weight_max, weight_max]; with
    ``everything`` also the PI gains into [0, kp_max], [0, ki_max], the centres within 1.5 x
    the speed limits and the spreads into [zeta_min, zeta_max].
    """
    theta_f, theta_g = o.theta_f, o.theta_g
    w = g.weight_max
    m = theta_f.shape[1]
    for i in range(2):
        for j in range(m):
            theta_f[i, j] = clip(theta_f[i, j], -w, w)
        theta_g[i] = clip(theta_g[i], g.g_min, g.g_max)
    if everything:
        kp, ki, c, zeta = o.kp, o.ki, o.c, o.zeta
        cb = g.c_bound
        for i in range(2):
            kp[i] = clip(kp[i], 0.0, g.kp_max)
            ki[i] = clip(ki[i], 0.0, g.ki_max)
        for j in range(m):
            c[j, 0] = clip(c[j, 0], -cb[0], cb[0])
            c[j, 1] = clip(c[j, 1], -cb[1], cb[1])
            zeta[j] = clip(zeta[j], g.zeta_min, g.zeta_max)


def check(g, o, control):
    """
    Answer whether the new state ``o`` may be committed: :data:`OK`, or what is wrong.

    :data:`COMMAND`: a command that is not finite (or beyond the limits); :data:`BOUNDS`: a
    learned quantity outside its projection's bounds (or not finite); :data:`FINITE`: an
    integral beyond its clamp, or the regression, dx_ref/dt, f_nom or the information
    matrices not finite. Every comparison is false for a NaN.
    """
    u, lim = o.u_prev, g.limit
    if control and not (abs(u[0]) <= lim[0] and abs(u[1]) <= lim[1]):
        return COMMAND
    kp, ki, theta_g = o.kp, o.ki, o.theta_g
    for i in range(2):
        if not (g.g_min <= theta_g[i] <= g.g_max and 0.0 <= kp[i] <= g.kp_max
                and 0.0 <= ki[i] <= g.ki_max):
            return BOUNDS
    theta_f, c, zeta = o.theta_f, o.c, o.zeta
    cb = g.c_bound
    for j in range(zeta.shape[0]):
        if not (abs(theta_f[0, j]) <= g.weight_max and abs(theta_f[1, j]) <= g.weight_max
                and g.zeta_min <= zeta[j] <= g.zeta_max and abs(c[j, 0]) <= cb[0]
                and abs(c[j, 1]) <= cb[1]):
            return BOUNDS
    il = g.integral_limit
    for i in range(2):
        if not (abs(o.int_e[i]) <= il[i] and abs(o.int_S[i]) <= il[i]):
            return FINITE
        if not (math.isfinite(o.f_nom_prev[i]) and math.isfinite(o.dx_ref[i])
                and math.isfinite(o.reg_y[i]) and math.isfinite(o.reg_u[i])
                and math.isfinite(o.eps2[i])):
            return FINITE
    if o.has_R:
        R = o.R
        n = R.shape[1]
        for i in range(2):
            for j in range(n):
                for k in range(n):
                    if not math.isfinite(R[i, j, k]):
                        return FINITE
    return OK


def sample(gains, state, control, learn, t, x0, x1, xr0, xr1, ua0, ua1):
    """
    Take one checked sample; return ``(status, new, output)``, ``new`` a copy of ``state``.

    ``control``: an update (Sw1 on: the control law, then Eqs. 51-55) or an observe with a
    measured ``x`` (Sw1 off: the prediction term only; the reference is the last command).
    ``learn``: the controller may learn from it. Then the sample: time ``t``, the measured
    velocities ``x``, the reference ``x_ref`` and the command ``ua`` applied over the last
    interval. In order: a pending engagement, dx_ref/dt (:func:`derivative`), the activations
    and f_nom, the least squares on the interval just ended (:func:`predict`, so the command
    uses the newest f^ and g^), Eq. 28 on each channel with anti-windup, Eqs. 51-55
    (:func:`track`), the memory of this sample, and :func:`check`. Nothing is learned from a
    first sample or after a gap (``dt`` 0: the integrals restart too).
    """
    new = state.copy()
    o = new[0]
    status = _sample(gains[0], o, control, learn, t, x0, x1, xr0, xr1, ua0, ua1)
    u, g = o.u_prev, o.theta_g
    output = SmnacOutput(float(u[0]), float(u[1]), _pair(o.S), _pair(o.e), _pair(o.S_D),
                         _pair(o.f_hat), _pair(g), float(o.weight_norm), bool(o.saturated),
                         bool(o.adapted))
    return status, new, output


def _pair(a):
    """Return the two elements of ``a`` as a tuple of floats."""
    return float(a[0]), float(a[1])


def _sample(g, o, control, learn, t, x0, x1, xr0, xr1, ua0, ua1):
    """Do :func:`sample`'s work on ``o``, the new state, in place; answer the status."""
    switched_on = o.engaging
    _engage(g, o)
    status, dt = derivative(g, o, t, xr0, xr1)
    if status != OK:
        return status
    c, zeta = o.c, o.zeta
    m = zeta.shape[0]
    xi = np.empty(m)
    activations(x0, x1, c, zeta, g.scale, xi)
    fn0, fn1 = f_nominal(g, x0, x1)
    # after a first sample or a gap the regression fills with fresh samples before it teaches
    # the noise of the regression's filtered difference quotient, squared (see predict)
    floor = (0.0, 0.0)
    if dt > 0.0:
        nz = quotient_noise(dt, g.prediction_filter)[1]
        sg = g.velocity_noise
        floor = ((sg[0] * nz) ** 2, (sg[1] * nz) ** 2)
        if o.bound_return > 0.0:
            bound_return(g, o, dt, control)
        o.holdoff = max(o.holdoff - dt, 0.0)
        if not switched_on:  # the hold-off of a switch back counts from its first sample
            o.pi_holdoff = max(o.pi_holdoff - dt, 0.0)
    else:
        o.holdoff = g.learn_holdoff
    settled = dt > 0.0 and o.holdoff <= 1e-9
    learn = learn and settled
    mode = g.mode
    # what the base executed over the interval: the applied command through its acceleration
    # limits (the setpoint ramp); an interval the limit held back teaches nothing
    ue = o.u_exec
    accel = (g.max_linear_acceleration, g.max_angular_acceleration)
    if dt > 0.0:
        delay = g.transport_delay
        m0, ue[0], held0 = delayed_ramp(ue[0], o.ua_prev[0], ua0, accel[0], dt, delay)
        m1, ue[1], held1 = delayed_ramp(ue[1], o.ua_prev[1], ua1, accel[1], dt, delay)
        # a limit not told is estimated: the setpoint of the ramp that predicts best
        if g.estimate_acceleration_limits and o.has_x_prev and (accel[0] == 0.0
                                                                or accel[1] == 0.0):
            b0, bh0, b1, bh1 = limit_bank(g, o, dt, x0, x1, ua0, ua1, settled)
            if accel[0] == 0.0:
                m0, held0 = b0, bh0
            if accel[1] == 0.0:
                m1, held1 = b1, bh1
        o.limited = held0 or held1
    else:  # a first sample, or after a gap: the base is taken to have reached the command
        m0, m1 = ua0, ua1
        held0 = held1 = False
        ue[0], ue[1], o.limited = ua0, ua1, False
        for i in range(2):
            for q in range(o.bank_set.shape[1]):
                o.bank_set[i, q] = ua0 if i == 0 else ua1
        o.bank_ready = False
    # the regression's filters run on every interval, learning or not (the hold-off, adapt
    # false, Sw1 off without learn_while_off): when learning starts they hold fresh samples,
    # not the start of the filter (one raw, noisy difference quotient)
    if dt > 0.0 and o.has_x_prev and mode != TRACKING:
        status = predict(g, o, dt, x0, x1, xi, fn0, fn1, m0, m1, not o.limited, learn)
        if status != OK:
            return status
    S, e, S_D, f_hat = o.S, o.e, o.S_D, o.f_hat
    u = o.u_prev
    if control:
        theta_f, kp, ki = o.theta_f, o.kp, o.ki
        if dt == 0.0:  # a first sample, or after a gap (an engagement restarted them)
            for i in range(2):
                o.int_e[i] = 0.0
                o.int_S[i] = 0.0
        x, xr, dx = (x0, x1), (xr0, xr1), o.dx_ref
        fn = (fn0, fn1)
        lam, phi, eta, il, lim = g.lambda_, g.boundary_layer, g.eta, g.integral_limit, g.limit
        free = True
        for i in range(2):
            net, g_i = model_terms(g, o, i, xi, floor[i])  # as far as the evidence carries it
            f_hat[i] = fn[i] + net
            u[i], S[i], e[i], S_D[i], int_e, int_S, free_i = control_law(
                x[i], xr[i], o.int_e[i], o.int_S[i], dt, lam[i], phi[i], eta[i], il[i],
                lim[i], f_hat[i], kp[i], ki[i], dx[i], g_i)
            u_guard = u[i]
            if o.hold[i] > 0.0:  # backed off: the reference, the SMNAC blending back in
                r = clip(xr[i], -lim[i], lim[i])
                blend = min(1.0, g.guard_hold)
                b = clip((blend - o.hold[i]) / blend, 0.0, 1.0)
                u[i] = r + b * (u[i] - r)
                free_i = False  # the integrals start when the hold ends
                u_guard = 0.0
                o.hold[i] = max(o.hold[i] - dt, 0.0)
            # within a told limit of the base's setpoint ramp; within an estimated one of the
            # last command, the estimate coming or going moving the command no faster: gone,
            # its rate grows by half each period until it no longer binds
            a_i, s_i = accel[i], ue[i]
            if a_i == 0.0 and dt > 0.0:
                if g.estimate_acceleration_limits and o.accel_hat[i] > 0.0:
                    o.slew[i] = o.accel_hat[i]
                elif o.slew[i] > 0.0:
                    o.slew[i] *= 1.5
                a_i, s_i = o.slew[i], ua0 if i == 0 else ua1
            if a_i != 0.0 and dt > 0.0:  # within what the base can reach in a period
                step = a_i * dt
                shaped = clip(u[i], s_i - step, s_i + step)
                free_i = free_i and shaped == u[i]
                if shaped == u[i] and accel[i] == 0.0 and o.accel_hat[i] == 0.0:
                    o.slew[i] = 0.0  # released
                u[i] = shaped
            elif held0 if i == 0 else held1:  # an estimated limit held the base back
                free_i = False
            if free_i:  # anti-windup: a saturated channel keeps its integrals
                o.int_e[i] = int_e
                o.int_S[i] = int_S
            free = free and free_i
            # the oscillation guard: the command from one limit to the other, unasked for
            o.reversals[i], o.last_limit[i], o.limit_ref[i] = reversals(
                o.reversals[i], o.last_limit[i], o.limit_ref[i], u_guard, xr[i], lim[i],
                abs(xr[i]) >= 0.8 * lim[i], dt)
        if g.oscillation_guard > 0.0 and (o.reversals[0] >= g.oscillation_guard
                                          or o.reversals[1] >= g.oscillation_guard):
            back_off(g, o, 0)
            back_off(g, o, 1)
        o.saturated = not free
        # the prediction term learns from the applied command even now; the S-driven laws
        # and the PI gains wait while saturated
        o.adapted = learn and (mode != TRACKING or free)
        if learn:
            track(g, o, dt, x0, x1, S, S_D, o.int_S, xi, ua0, ua1, not free)
            if mode != PREDICTION:  # the centres and spreads may have moved
                activations(x0, x1, c, zeta, g.scale, xi)
        wn = 0.0
        for i in range(2):
            for j in range(m):
                wn += theta_f[i, j] * theta_f[i, j]
        o.weight_norm = math.sqrt(wn)
    else:
        u[0], u[1] = xr0, xr1
        for i in range(2):
            S[i] = e[i] = S_D[i] = f_hat[i] = 0.0
        o.weight_norm = 0.0
        o.saturated = o.adapted = False
    model_gap(g, o, dt, xi, floor)
    band(o, dt, x0, x1, learn)
    o.ua_prev[0], o.ua_prev[1] = ua0, ua1  # the servos see it early in the next interval
    # this sample is the start of the next interval's regression
    o.reg_ready = o.reg_ready and dt > 0.0
    o.t_prev = t
    o.has_x_prev = True
    o.x_prev[0], o.x_prev[1] = x0, x1
    o.f_nom_prev[0], o.f_nom_prev[1] = fn0, fn1
    for j in range(m):
        o.xi_prev[j] = xi[j]
    return check(g, o, control)


def reference_sample(gains, state, t, xr0, xr1):
    """
    Take a reference alone (Sw1 off, no measured ``x``); return ``(status, new)``.

    dx_ref/dt and the time advance, a pending engagement is applied; nothing else changes.
    The status is :data:`OK` or :data:`DERIVATIVE`.
    """
    new = state.copy()
    o = new[0]
    _engage(gains[0], o)
    status, _ = derivative(gains[0], o, t, xr0, xr1)
    o.t_prev = t
    return status, new


#: the laws that the two samples call: the compiled backend compiles them with the samples
LAWS = (clip, f_nominal, _difference, activations, gradients, filtered_derivative, control_law,
        forgetting, quotient_noise, cholesky_solve, ramp, delayed_ramp, limit_bank, relearn,
        authority, reversals, toward_start, back_off, derivative, _engage, band_correlation,
        guard_bound, start_net, model_terms, bound_return, model_gap, band, predict, track,
        project, check, _sample, _pair)
