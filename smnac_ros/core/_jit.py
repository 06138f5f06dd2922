"""
The SMNAC's sample compiled with numba (issue 9: a fast core): one kernel per sample.

:func:`step` does the numeric work of one :meth:`~smnac_ros.core.smnac.Smnac.update` (or of
one :meth:`~smnac_ros.core.smnac.Smnac.observe` with a measured ``x``) in compiled code: the
dx_ref/dt filter, the activations, the prediction regression's filter, the forgetting and the
dead zone, the information matrices and their solve (a Cholesky factor of each channel's
``R_i``, which is symmetric positive definite), the projection, the two channels' control
law (Eqs. 12-13, 28, 31, 44), the S-driven laws (Eqs. 51-55) with the leakage, and the
finiteness and bound checks of the commit. It is the numpy path of ``smnac.py``
(``Smnac._predict``, ``_control_law``, ``_track_step``, ``_project``, ``_invalid``,
``FilteredDerivative._advance``) written out element by element in the same order of
operations, except the sums (the matrix-vector products, the norm) and the solve, which round
differently (within 1e-10 of the reference on the test scenarios of test_fast_core).

The kernel takes plain float64 arrays and scalars and changes nothing it is given but
``buf``, a fresh array of ``offsets(m)[-1]`` numbers that the caller allocates per sample:
the header of :data:`HEADER` numbers (the command and internals, the new memory's floats,
what changed), then the new state's arrays at the offsets of :func:`offsets`, then scratch
space. The committed state comes in laid out the same way (the last sample's buffer), so a
rejected sample leaves the controller as it was and an accepted one is committed by
assignment of views of ``buf``.

Departures from the numpy path, all within rounding: the solve is a Cholesky factorisation
(``np.linalg.solve`` is LU) that uses the upper triangle of ``R_i`` (symmetric by construction;
a loaded one is symmetric to 1e-9), and it rejects a sample whose ``R_i`` has a pivot that is
not positive (:data:`SINGULAR`; numpy rejects an exactly singular matrix, and a NaN pivot
gives a step that is not finite for both); the norm of the weights is a square root of a sum
(``math.hypot`` there). Every adaptation mode (prediction, tracking, composite) is compiled.

Caching: numba keeps the compiled kernel in ``__pycache__`` beside this file, or, where that
is not writable (a read-only install), in its user-wide cache (``~/.cache/numba``,
``NUMBA_CACHE_DIR``). An empty cache costs a compile of about 6 s at the import of
``smnac.py``; a warm one about 0.2 s on top of numba's own import (0.2-0.3 s). Where no cache
directory is writable numba refuses to make a cached function; this module then cannot be
imported and ``smnac.py`` keeps to its numpy path, as without numba or with ``SMNAC_JIT=0``.
"""

from __future__ import annotations

import math

from numba import boolean, config as numba_config, float64, int64, njit
import numpy as np
from smnac_ros.core.smnac import controller as smnac_py

__all__ = ['step', 'offsets', 'constants', 'numba_config', 'HEADER', 'OK', 'SINGULAR', 'STEP',
           'COMMAND', 'BOUNDS', 'FINITE', 'DERIVATIVE', 'RESTART', 'FILTER_SAMPLE', 'GIVEN',
           'PREDICTION', 'TRACKING', 'COMPOSITE']

#: what :func:`step` answers: the sample is taken, or why not (the numpy path's SampleErrors)
OK, SINGULAR, STEP, COMMAND, BOUNDS, FINITE, DERIVATIVE = 0, 1, 2, 3, 4, 5, 6
#: how dx_ref/dt is had: the filter restarts, filters the sample, or the caller gives it
RESTART, FILTER_SAMPLE, GIVEN = 0, 1, 2
#: the adaptation laws, as the constants give them
PREDICTION, TRACKING, COMPOSITE = 0, 1, 2

# the constants vector (:func:`constants`), index by index
LAM0, LAM1, PHI0, PHI1, ETA0, ETA1, IL0, IL1, LIM0, LIM1, SC0, SC1 = range(12)
TH1, TH2, TH3, TH4, TH5, TH6, PRIOR_ON, FILTER, RHO_T, SIGMAS, MEMORY, MEMORY_MIN = range(12, 24)
NOISE0, NOISE1, TOL0, TOL1, GAM1, GAM2, GAM3, GAM4, GAM5, LEAK = range(24, 34)
G_MIN, G_MAX, W_MAX, Z_MIN, Z_MAX, KP_MAX, KI_MAX, CB0, CB1, DZ0, DZ1, MODE, TAU = range(34, 47)
N_CONSTANTS = 47

# the header of buf: the command and internals, the new memory's floats, what changed
U0, U1, S0, S1, E0, E1, SD0, SD1, FH0, FH1, G0, G1, WNORM, SAT, ADAPTED = range(15)
IE0, IE1, IS0, IS1, FN0, FN1, YF0, YF1, UF0, UF1, E20, E21, READY, X0, X1 = range(15, 30)
HAS_PREV, HAS_R, P_NEW, R_NEW, REG_NEW, RXI_NEW, CZ_NEW, K_NEW = range(30, 38)
#: the memory's floats in the header, IE0 to HAS_R: what the next sample starts from
MEMORY_SLOTS = slice(IE0, HAS_R + 1)
#: numbers in the header of buf
HEADER = 38

_SIGNATURE = int64(float64[::1], float64[:, ::1], float64[::1], float64[::1], boolean, boolean,
                   boolean, int64, *([float64] * 7))


def constants(cfg, nominal: tuple[float, ...]) -> np.ndarray:
    """Return the constants vector of :func:`step` for a ``SmnacConfig`` and the nominal theta."""
    v = np.zeros(N_CONSTANTS)
    v[LAM0], v[LAM1] = cfg.lambda_
    v[PHI0], v[PHI1] = cfg.boundary_layer
    v[ETA0], v[ETA1] = cfg.eta
    v[IL0], v[IL1] = cfg.integral_limit
    v[LIM0], v[LIM1] = cfg.max_linear_speed, cfg.max_angular_speed
    v[SC0], v[SC1] = 1.0 / v[LIM0], 1.0 / v[LIM1]
    v[TH1:TH6 + 1] = nominal
    v[PRIOR_ON] = 1.0 if cfg.model_prior else 0.0
    v[FILTER], v[RHO_T], v[SIGMAS] = (cfg.prediction_filter, cfg.prediction_prior,
                                      cfg.dead_zone_sigmas)
    v[MEMORY], v[MEMORY_MIN] = cfg.prediction_memory, cfg.prediction_memory_min
    v[NOISE0], v[NOISE1] = cfg.velocity_noise
    v[TOL0], v[TOL1] = cfg.prediction_tolerance
    v[GAM1:GAM5 + 1] = cfg.gamma
    v[LEAK] = cfg.leakage
    v[G_MIN], v[G_MAX], v[W_MAX] = cfg.g_min, cfg.g_max, cfg.weight_max
    v[Z_MIN], v[Z_MAX], v[KP_MAX], v[KI_MAX] = cfg.zeta_min, cfg.zeta_max, cfg.kp_max, cfg.ki_max
    v[CB0], v[CB1] = 1.5 * v[LIM0], 1.5 * v[LIM1]
    v[DZ0], v[DZ1] = cfg.tracking_dead_zone
    v[MODE] = {'prediction': PREDICTION, 'tracking': TRACKING,
               'composite': COMPOSITE}[cfg.adaptation]
    v[TAU] = cfg.derivative_time_constant
    return v


def offsets(m: int) -> tuple[int, ...]:
    """
    Return where the new arrays start in buf for ``m`` neurons, and the size of buf.

    In this order: theta_f (2 x m), theta_g (2), kP (2), kI (2), the centres (m x 2), the
    spreads (m), the information matrices (2 x (m + 1) x (m + 1)), the regression's filtered
    activations (m), the activations of the sample (m), dx_ref/dt (2) and the sample of the
    derivative filter (2); then the kernel's scratch space, up to the size of buf.
    """
    n = m + 1
    # the scratch: p, phi, rhs and the step (2 (m + 1) each), the new R (2 (m + 1)^2), the
    # Cholesky factor ((m + 1)^2), the forward solve (m + 1), the gradients (3 m)
    sizes = (2 * m, 2, 2, 2, 2 * m, m, 2 * n * n, m, m, 2, 2, 3 * n * n + 9 * n + 3 * m)
    out, o = [], HEADER
    for s in sizes:
        out.append(o)
        o += s
    return (*out, o)


@njit(cache=True)
def _clip(v, lo, hi):
    """Return ``v`` clipped to ``[lo, hi]`` (a NaN stays a NaN, as with np.clip)."""
    return lo if v < lo else hi if v > hi else v


@njit(cache=True)
def activations(x0, x1, c, zeta, s0, s1, out):
    """Write ``xi`` of Eq. 26 at ``(x0, x1)`` into ``out``, on velocities scaled by s0, s1."""
    xs0, xs1 = x0 * s0, x1 * s1
    for j in range(c.shape[0]):
        d0 = xs0 - c[j, 0] * s0
        d1 = xs1 - c[j, 1] * s1
        z = zeta[j]
        out[j] = math.exp(-(z * z) * (d0 * d0 + d1 * d1))


@njit(cache=True)
def gradients(x0, x1, c, zeta, s0, s1, xi, dxi_dc, dxi_dzeta):
    """Write ``dxi/dc`` and ``dxi/dzeta`` of Eq. 39 at ``(x0, x1)``, scaled as activations."""
    xs0, xs1 = x0 * s0, x1 * s1
    for j in range(c.shape[0]):
        d0 = xs0 - c[j, 0] * s0
        d1 = xs1 - c[j, 1] * s1
        z = zeta[j]
        k = 2.0 * z * z * xi[j]
        dxi_dc[j, 0] = k * d0
        dxi_dc[j, 1] = k * d1
        dxi_dzeta[j] = -2.0 * z * (d0 * d0 + d1 * d1) * xi[j]


@njit(cache=True)
def solve(R, rhs, out, up, y):
    """
    Write ``R_i^-1 rhs_i`` of both channels into ``out``; False if an ``R_i`` is not definite.

    Cholesky: ``R_i = U^T U`` from the upper triangle of ``R_i`` (row by row, each row
    updating the rows below it), then the two triangular solves; ``up`` (n x n) and ``y`` (n)
    are scratch space. A pivot that is zero or negative (an ``R_i`` that is not positive
    definite) answers False; a NaN goes through into ``out``.
    """
    n = R.shape[1]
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


@njit(cache=True)
def _forgetting(e, e2, sigma_y, tol, sigmas, beta, dt, memory, memory_min):
    """Return ``(eps_D, eps2, lambda)`` of one channel (``smnac._forgetting``)."""
    b = sigmas * sigma_y
    eps_D = e - (-b if e < -b else b if e > b else e)
    e2 = e2 + beta * (e * e - e2)
    memory = max(memory / (1.0 + e2 / (sigma_y * sigma_y + tol * tol)), memory_min)
    return eps_D, e2, math.exp(-dt / memory)


#: Eq. 28 on one channel: the numpy path's own function (smnac._control_law), compiled
_control_law = njit(cache=True)(smnac_py._control_law)


@njit(_SIGNATURE, cache=True)
def step(cv, p0, prev, buf, control, learn, zero_int, dmode, x0, x1, xr0, xr1, ua0, ua1, dt):
    """
    Do one sample's numeric work; write the new state into ``buf`` and answer a status.

    ``cv``: :func:`constants`; ``p0``: the start that the least squares' prior and the
    leakage pull towards (row i: theta_f,i then g_i); ``prev``: the committed state laid out
    as the state part of buf (up to the scratch space: the last sample's buf, or one made
    alike); ``buf``: where the new state goes, every array of it (those that did not change
    copied), with the header saying what changed; ``control``: an update (the control law and
    the S-driven laws) or an observe (the prediction term only); ``learn``: the prediction
    term may learn; ``zero_int``: the integrals restart from zero (an engagement, a first
    sample, a gap); ``dmode``: :data:`RESTART` (dx_ref/dt is zero), :data:`FILTER_SAMPLE` (the
    filter takes ``x_ref`` ``dt`` after its last sample) or :data:`GIVEN` (``prev`` holds
    dx_ref/dt); then the checked sample: ``x``, ``x_ref``, the applied command and ``dt``.

    :data:`OK`, or why the sample is rejected: :data:`DERIVATIVE` (dx_ref/dt would not be
    finite), :data:`SINGULAR` / :data:`STEP` (the least squares cannot take it),
    :data:`COMMAND` (a command that is not finite), :data:`BOUNDS` (a learned value outside
    its projection's bounds) or :data:`FINITE` (an integral, the regression, f_nom or ``R``
    not finite): the numpy path's checks, in its order.
    """
    m = p0.shape[1] - 1
    n = m + 1
    o_tf = HEADER
    o_tg = o_tf + 2 * m
    o_kp = o_tg + 2
    o_ki = o_kp + 2
    o_c = o_ki + 2
    o_z = o_c + 2 * m
    o_R = o_z + m
    o_rxi = o_R + 2 * n * n
    o_xi = o_rxi + m
    o_dv = o_xi + m
    o_dp = o_dv + 2
    o_w = o_dp + 2
    theta_f = prev[o_tf:o_tg].reshape((2, m))
    theta_g = prev[o_tg:o_kp]
    kp = prev[o_kp:o_ki]
    ki = prev[o_ki:o_c]
    c = prev[o_c:o_z].reshape((m, 2))
    zeta = prev[o_z:o_R]
    R_prev = prev[o_R:o_rxi].reshape((2, n, n))
    reg_xi = prev[o_rxi:o_xi]
    xi_prev = prev[o_xi:o_dv]
    fval = prev[o_dv:o_dp]
    fprev = prev[o_dp:o_w]
    tf_new = buf[o_tf:o_tg].reshape((2, m))
    tg_new = buf[o_tg:o_kp]
    kp_new = buf[o_kp:o_ki]
    ki_new = buf[o_ki:o_c]
    c_new = buf[o_c:o_z].reshape((m, 2))
    z_new = buf[o_z:o_R]
    R_new = buf[o_R:o_rxi].reshape((2, n, n))
    rxi = buf[o_rxi:o_xi]
    xi = buf[o_xi:o_dv]
    # the scratch space
    w_p = buf[o_w:o_w + 2 * n].reshape((2, n))
    w_phi = buf[o_w + 2 * n:o_w + 4 * n].reshape((2, n))
    w_rhs = buf[o_w + 4 * n:o_w + 6 * n].reshape((2, n))
    w_dp = buf[o_w + 6 * n:o_w + 8 * n].reshape((2, n))
    o = o_w + 8 * n
    w_R = buf[o:o + 2 * n * n].reshape((2, n, n))
    o += 2 * n * n
    w_low = buf[o:o + n * n].reshape((n, n))
    o += n * n
    w_y = buf[o:o + n]
    o += n
    w_dc = buf[o:o + 2 * m].reshape((m, 2))
    w_dz = buf[o + 2 * m:o + 3 * m]
    lim0, lim1, s0, s1 = cv[LIM0], cv[LIM1], cv[SC0], cv[SC1]
    mode = int(cv[MODE])
    if zero_int:
        ie0 = ie1 = is0 = is1 = 0.0
    else:
        ie0, ie1, is0, is1 = prev[IE0], prev[IE1], prev[IS0], prev[IS1]
    xp0, xp1, fp0, fp1 = prev[X0], prev[X1], prev[FN0], prev[FN1]
    yf0, yf1, uf0, uf1, e20, e21 = prev[YF0], prev[YF1], prev[UF0], prev[UF1], prev[E20], prev[E21]
    ready, has_prev, has_R = prev[READY] != 0.0, prev[HAS_PREV] != 0.0, prev[HAS_R] != 0.0
    # -- dx_ref/dt: the first-order filtered difference quotient (FilteredDerivative) ----------
    if dmode == FILTER_SAMPLE:
        kf = dt / (cv[TAU] + dt)
        v = fval[0]
        dxr0 = v + kf * ((xr0 - fprev[0]) / dt - v)
        v = fval[1]
        dxr1 = v + kf * ((xr1 - fprev[1]) / dt - v)
        if not (math.isfinite(dxr0) and math.isfinite(dxr1)):
            return DERIVATIVE
    elif dmode == GIVEN:
        dxr0, dxr1 = fval[0], fval[1]
    else:
        dxr0 = dxr1 = 0.0
    buf[o_dv], buf[o_dv + 1], buf[o_dp], buf[o_dp + 1] = dxr0, dxr1, xr0, xr1
    activations(x0, x1, c, zeta, s0, s1, xi)
    if cv[PRIOR_ON] != 0.0:
        fn0 = (cv[TH3] * x1 * x1 - cv[TH4] * x0) / cv[TH1]
        fn1 = (-cv[TH5] * x0 * x1 - cv[TH6] * x1) / cv[TH2]
    else:
        fn0, fn1 = 0.0, 0.0
    learn = learn and dt > 0.0
    p_new = R_changed = reg_new = rxi_new = cz_new = k_new = False
    tf, tg, kpc, kic, cc, zc = theta_f, theta_g, kp, ki, c, zeta
    # -- the prediction term (Smnac._predict) -------------------------------------------------
    if learn and has_prev and mode != TRACKING:
        y0 = (x0 - xp0) / dt - 0.5 * (fp0 + fn0)
        y1 = (x1 - xp1) / dt - 0.5 * (fp1 + fn1)
        u0c = _clip(ua0, -lim0, lim0)
        u1c = _clip(ua1, -lim1, lim1)
        alpha = dt / (cv[FILTER] + dt)
        reg_new = rxi_new = True
        if not ready:
            yf0, yf1, uf0, uf1 = y0, y1, u0c, u1c
            for j in range(m):
                rxi[j] = 0.5 * (xi_prev[j] + xi[j])
            ready = True
        else:
            yf0 = yf0 + alpha * (y0 - yf0)
            yf1 = yf1 + alpha * (y1 - yf1)
            a_keep, a_half = 1.0 - alpha, 0.5 * alpha
            for j in range(m):
                rxi[j] = a_keep * reg_xi[j] + a_half * (xi_prev[j] + xi[j])
            uf0 = uf0 + alpha * (u0c - uf0)
            uf1 = uf1 + alpha * (u1c - uf1)
            net0 = net1 = 0.0
            for j in range(m):
                net0 += theta_f[0, j] * rxi[j]
                net1 += theta_f[1, j] * rxi[j]
            noise = alpha / dt * math.sqrt(2.0 / (2.0 - alpha))
            beta = dt / (1.0 + dt)
            rho = cv[RHO_T] / dt
            sig, mem, mem_min = cv[SIGMAS], cv[MEMORY], cv[MEMORY_MIN]
            eD0, e20, lam0 = _forgetting(yf0 - (net0 + theta_g[0] * uf0), e20, cv[NOISE0] * noise,
                                         cv[TOL0], sig, beta, dt, mem, mem_min)
            eD1, e21, lam1 = _forgetting(yf1 - (net1 + theta_g[1] * uf1), e21, cv[NOISE1] * noise,
                                         cv[TOL1], sig, beta, dt, mem, mem_min)
            R_base = R_prev
            if not has_R:  # the prior R0 = rho I at the start of learning
                for i in range(2):
                    for j in range(n):
                        for k in range(n):
                            R_new[i, j, k] = rho if j == k else 0.0
                R_base = R_new
                R_changed = True
            if eD0 != 0.0 or eD1 != 0.0:
                # p_i = (theta_f,i, g_i), phi_i = (xi_f, u_f,i): the new R_i and the step
                for i in range(2):
                    for j in range(m):
                        w_p[i, j] = theta_f[i, j]
                        w_phi[i, j] = rxi[j]
                    w_p[i, m] = theta_g[i]
                w_phi[0, m], w_phi[1, m] = uf0, uf1
                lam = (lam0, lam1)
                prior = ((1.0 - lam0) * rho, (1.0 - lam1) * rho)
                err = (eD0, eD1)
                for i in range(2):
                    for j in range(n):
                        for k in range(n):
                            w_R[i, j, k] = lam[i] * R_base[i, j, k] + w_phi[i, j] * w_phi[i, k]
                        w_R[i, j, j] += prior[i]
                        w_rhs[i, j] = w_phi[i, j] * err[i] + prior[i] * (p0[i, j] - w_p[i, j])
                if not solve(w_R, w_rhs, w_dp, w_low, w_y):
                    return SINGULAR
                for i in range(2):
                    for j in range(n):
                        if not math.isfinite(w_dp[i, j]):  # the projection would hide it
                            return STEP
                w_max, g_min, g_max = cv[W_MAX], cv[G_MIN], cv[G_MAX]
                for i in range(2):
                    keep = err[i] != 0.0
                    src = w_R if keep else R_base
                    for j in range(n):
                        for k in range(n):
                            R_new[i, j, k] = src[i, j, k]
                    for j in range(m):
                        v = w_p[i, j] + (w_dp[i, j] if keep else 0.0)
                        tf_new[i, j] = _clip(v, -w_max, w_max)
                    tg_new[i] = _clip(w_p[i, m] + (w_dp[i, m] if keep else 0.0), g_min, g_max)
                R_changed = p_new = True
                tf, tg = tf_new, tg_new
    out0 = out1 = sa0 = sa1 = e_0 = e_1 = sd0 = sd1 = fh0 = fh1 = 0.0
    nie0, nie1, nis0, nis1 = ie0, ie1, is0, is1
    adapted = False
    if control:
        # -- Eq. 28 on each channel, with f^ = f_nom + theta_f xi (Eq. 29) ---------------------
        net0 = net1 = 0.0
        for j in range(m):
            net0 += tf[0, j] * xi[j]
            net1 += tf[1, j] * xi[j]
        fh0, fh1 = fn0 + net0, fn1 + net1
        out0, sa0, e_0, sd0, _, a_ie0, a_is0, free0 = _control_law(
            x0, xr0, ie0, is0, dt, cv[LAM0], cv[PHI0], cv[ETA0], cv[IL0], lim0, fh0, kp[0],
            ki[0], dxr0, tg[0])
        out1, sa1, e_1, sd1, _, a_ie1, a_is1, free1 = _control_law(
            x1, xr1, ie1, is1, dt, cv[LAM1], cv[PHI1], cv[ETA1], cv[IL1], lim1, fh1, kp[1],
            ki[1], dxr1, tg[1])
        saturated = not (free0 and free1)
        adapted = learn and (mode != TRACKING or not saturated)
        # anti-windup: a saturated channel keeps its integrals
        if free0:
            nie0, nis0 = a_ie0, a_is0
        if free1:
            nie1, nis1 = a_ie1, a_is1
        if learn:
            # -- Eqs. 51-55, the leakage, the projection (Smnac._track_step) ------------------
            g3 = cv[GAM3]
            sigma = cv[LEAK]
            s_driven = mode != PREDICTION and not saturated
            full = s_driven or sigma != 0.0
            if not saturated:
                kp0, kp1, ki0, ki1 = kp[0], kp[1], ki[0], ki[1]
                if not (sd0 == 0.0 and sd1 == 0.0 and not full and kp0 > 0.0 and kp1 > 0.0
                        and ki0 > 0.0 and ki1 > 0.0):
                    kp_new[0] = kp0 + dt * g3 * sd0 * sa0
                    kp_new[1] = kp1 + dt * g3 * sd1 * sa1
                    ki_new[0] = ki0 + dt * g3 * sd0 * a_is0
                    ki_new[1] = ki1 + dt * g3 * sd1 * a_is1
                    if not full:
                        for i in range(2):
                            kp_new[i] = _clip(kp_new[i], 0.0, cv[KP_MAX])
                            ki_new[i] = _clip(ki_new[i], 0.0, cv[KI_MAX])
                    kpc, kic, k_new = kp_new, ki_new, True
            if s_driven:
                SL0 = sa0 - _clip(sa0, -cv[DZ0], cv[DZ0])
                SL1 = sa1 - _clip(sa1, -cv[DZ1], cv[DZ1])
                gradients(x0, x1, c, zeta, s0, s1, xi, w_dc, w_dz)
                k1, k2, k4, k5 = dt * cv[GAM1], dt * cv[GAM2], dt * cv[GAM4], dt * cv[GAM5]
                for j in range(m):
                    s = tf[0, j] * SL0 + tf[1, j] * SL1  # sum_i S_L,i theta_f,ij
                    tf_new[0, j] = tf[0, j] + k1 * (SL0 * xi[j])
                    tf_new[1, j] = tf[1, j] + k1 * (SL1 * xi[j])
                    c_new[j, 0] = c[j, 0] + k4 * s * w_dc[j, 0] * s0
                    c_new[j, 1] = c[j, 1] + k4 * s * w_dc[j, 1] * s1
                    z_new[j] = zeta[j] + k5 * s * w_dz[j]
                tg_new[0] = tg[0] + k2 * SL0 * ua0
                tg_new[1] = tg[1] + k2 * SL1 * ua1
                tf, tg, cc, zc = tf_new, tg_new, c_new, z_new
            if sigma != 0.0:
                ks = dt * sigma
                for i in range(2):
                    for j in range(m):
                        tf_new[i, j] = tf[i, j] - ks * (tf[i, j] - p0[i, j])
                    tg_new[i] = tg[i] - ks * (tg[i] - p0[i, m])
                tf, tg = tf_new, tg_new
            if full:  # the projection of everything (Smnac._project)
                w_max = cv[W_MAX]
                for i in range(2):
                    for j in range(m):
                        tf_new[i, j] = _clip(tf[i, j], -w_max, w_max)
                    tg_new[i] = _clip(tg[i], cv[G_MIN], cv[G_MAX])
                    kp_new[i] = _clip(kpc[i], 0.0, cv[KP_MAX])
                    ki_new[i] = _clip(kic[i], 0.0, cv[KI_MAX])
                for j in range(m):
                    c_new[j, 0] = _clip(cc[j, 0], -cv[CB0], cv[CB0])
                    c_new[j, 1] = _clip(cc[j, 1], -cv[CB1], cv[CB1])
                    z_new[j] = _clip(zc[j], cv[Z_MIN], cv[Z_MAX])
                tf, tg, kpc, kic, cc, zc = tf_new, tg_new, kp_new, ki_new, c_new, z_new
                p_new = k_new = cz_new = True
        if learn and mode != PREDICTION:  # the centres and spreads may have moved
            activations(x0, x1, cc, zc, s0, s1, xi)
        wn = 0.0
        for i in range(2):
            for j in range(m):
                wn += tf[i, j] * tf[i, j]
        buf[WNORM] = math.sqrt(wn)
        buf[SAT] = 1.0 if saturated else 0.0
    else:
        buf[WNORM] = buf[SAT] = 0.0
    buf[U0], buf[U1], buf[S0], buf[S1], buf[E0], buf[E1] = out0, out1, sa0, sa1, e_0, e_1
    buf[SD0], buf[SD1], buf[FH0], buf[FH1], buf[G0], buf[G1] = sd0, sd1, fh0, fh1, tg[0], tg[1]
    buf[ADAPTED] = 1.0 if adapted else 0.0
    buf[IE0], buf[IE1], buf[IS0], buf[IS1] = nie0, nie1, nis0, nis1
    buf[FN0], buf[FN1], buf[YF0], buf[YF1], buf[UF0], buf[UF1] = fn0, fn1, yf0, yf1, uf0, uf1
    buf[E20], buf[E21], buf[READY] = e20, e21, 1.0 if ready and dt > 0.0 else 0.0
    buf[X0], buf[X1], buf[HAS_PREV] = x0, x1, 1.0
    buf[HAS_R] = 1.0 if has_R or R_changed else 0.0
    buf[P_NEW], buf[R_NEW] = 1.0 if p_new else 0.0, 1.0 if R_changed else 0.0
    buf[REG_NEW], buf[RXI_NEW] = 1.0 if reg_new else 0.0, 1.0 if rxi_new else 0.0
    buf[CZ_NEW], buf[K_NEW] = 1.0 if cz_new else 0.0, 1.0 if k_new else 0.0
    # what did not change, copied: buf holds the whole state the next sample starts from
    if not p_new:
        tf_new[:, :] = theta_f
        tg_new[:] = theta_g
    if not k_new:
        kp_new[:] = kp
        ki_new[:] = ki
    if not cz_new:
        c_new[:, :] = c
        z_new[:] = zeta
    if not R_changed:
        if has_R:
            R_new[:, :, :] = R_prev
        else:
            R_new[:, :, :] = 0.0
    if not rxi_new:
        rxi[:] = reg_xi
    # -- the commit's checks (Smnac._invalid): every comparison is false for a NaN -------------
    if control and not (abs(out0) <= lim0 and abs(out1) <= lim1):
        return COMMAND
    if p_new:
        for i in range(2):
            if not cv[G_MIN] <= tg[i] <= cv[G_MAX]:
                return BOUNDS
    if k_new:
        for i in range(2):
            if not (0.0 <= kpc[i] <= cv[KP_MAX] and 0.0 <= kic[i] <= cv[KI_MAX]):
                return BOUNDS
    if p_new:
        for i in range(2):
            for j in range(m):
                if not abs(tf[i, j]) <= cv[W_MAX]:
                    return BOUNDS
    if cz_new:
        for j in range(m):
            if not (cv[Z_MIN] <= zc[j] <= cv[Z_MAX] and abs(cc[j, 0]) <= cv[CB0]
                    and abs(cc[j, 1]) <= cv[CB1]):
                return BOUNDS
    if not (abs(nie0) <= cv[IL0] and abs(nie1) <= cv[IL1] and abs(nis0) <= cv[IL0]
            and abs(nis1) <= cv[IL1]):
        return FINITE
    total = fn0 + fn1 + dxr0 + dxr1 + yf0 + yf1 + uf0 + uf1 + e20 + e21
    if not math.isfinite(total):
        for v in (fn0, fn1, dxr0, dxr1, yf0, yf1, uf0, uf1, e20, e21):
            if not math.isfinite(v):
                return FINITE
    if R_changed:
        for i in range(2):
            for j in range(n):
                for k in range(n):
                    if not math.isfinite(R_new[i, j, k]):
                        return FINITE
    return OK
