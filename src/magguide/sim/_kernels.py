"""Every compiled (numba) function of MagGuide, with one set of compile flags.

Conventions (SI units throughout): the engine's continuous state is
``X = (q [6], q̇ [6], Φ [n_magnets], x_c [continuous controller], E [7 accumulators])``;
the packed arrays are described below. The kernels are called only from
:mod:`magguide.sim.engine` (the driver, :class:`~magguide.sim.engine.Engine`) and from the
travel and roller-guide modules of :mod:`magguide.ride`. Their pure-Python twins are
:mod:`magguide.sim.reference` (the same right-hand side written with numpy, integrated by
``solve_ivp``), :class:`~magguide.ride.rollerguide.RollerGuide`'s reference model in the
tests, :meth:`magguide.model.sensors.NoiseStream.rows` (of :func:`noise_rows`, equal to
the bit) and ``TravelProfile._state_numpy`` (of :func:`profile_state`, to 1e-14).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (
    _C_BACKUP,
    _C_CB,
    _C_DELTA0,
    _C_IMAX,
    _C_INV_MU0A,
    _C_KB,
    _C_RES,
    _C_RM_GAP,
    _C_RM_PM,
    _C_SLOPE,
    _C_STEP,
    _C_THETA_PM,
    _C_TURNS,
    _C_UMAX,
    _I_DROPPED,
    _I_NEV,
    _I_SEG,
    _I_STATUS,
    CONTACT_DAMPING_DEPTH,
    N_ACC,
    STATUS_GAP,
    STATUS_NONFINITE,
    STATUS_OK,
)

# ---------------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------------
#
# Packed layouts (few arguments per kernel, so numba inlines them):
#   mc   (8, nm):         the magnets as columns (PlantModel.columns): point r_x, r_y, r_z,
#                         half (±1), pull direction n_x, n_y, n_z, 0
#   mag  (nm, 4):         axis row, sign along the axis (PlantModel.packed; not read here),
#                         pair index, sign in the pair
#   pairs (np, 2) int64:  positive, negative magnet of each pair
#   ctl  (nxc + np, nxc + ny + np [+ 1]): [[Ac, Bc, Bw], [Cc, Dc, 0]] acting on
#                         v = (x_c, y, U_sat − U); an optional last column bounds |x_c|
#   cend (nxc + np,) int64: one past the last nonzero (x_c, y) column of each row of ctl
#                         (LinearController.row_ends; the digital product stops there)
#   body (n_seg, 96):     M⁻¹ (36), S_top, S_bottom (6), I_top, I_bottom (18), jump (36)
#   snz  (n_nz, 4):       row, column, K_s, C_s of the structural matrices' nonzeros
#   wm   (8, nm):         δ, δ̇, Θ, i, F, F_c, U_cmd, U_eff of each magnet
#   acc  (n_acc, 8):      accelerometers: r_x, r_y, r_z, half (±1), e_x, e_y, e_z, g
#   sin  (n_samples, n_si): per-sample inputs of the controller: ρ (the schedule), then
#                         the values of the n_si − 1 input channels (feedforward)
#
# Measurement vector y: (s [np], ṡ [np], Θd [np]) and, for controllers that ask for more
# (ny = sens.shape[1] > 3·np, see _measure_extended), (−s_neg [np], accelerometers [n_acc],
# ρ·s_mid [np], inputs [n_si − 1]).

_W_DELTA, _W_DDELTA, _W_THETA, _W_CUR, _W_FORCE, _W_FC, _W_UCMD, _W_UEFF = range(8)
_B_MINV, _B_S, _B_I, _B_JUMP, _B_WIDTH = 0, 36, 42, 60, 96

# Fused multiply-adds ("contract") are allowed: the one place where they would break an
# exact cancellation, the moments of mirror-image points, sums by sign (_add_signed).
_FASTMATH = {"reassoc", "nsz", "arcp", "contract"}
# nogil: the engine makes a chunk's inputs (travel_inputs, noise_rows, …) on a second thread
# while the step kernel integrates the one before (magguide.sim.engine._Prefetch)
_JIT = {"cache": True, "error_model": "numpy", "fastmath": _FASTMATH, "nogil": True}
# The step kernels run without numba's reference counting (they allocate nothing: the
# Engine hands them their work arrays). With it, every inlined helper that branches on an
# array paid atomic increments and decrements of its arrays' counts on each call:
# measured 1843 → 813 ns per step when only one such helper was added, and the kernels as
# they stood at 755 ns per step spent ~40 % of their time there.
_STEP_JIT = {**_JIT, "_nrt": False}
_INLINE = {"cache": True, "error_model": "numpy", "inline": "always"}
# Small or rarely called helpers are ordinary functions, compiled once and inlined by LLVM
# (or called): numba's own inlining copies a helper into every call site, which took most
# of the compile time. Digital kernel 18.6 → 9.2 s to compile, the same speed (639 and
# 636 ns per step); the stage helpers with array arguments stay numba-inlined (as ordinary
# functions the kernel was 6 % slower).
_LEAF = {"cache": True, "error_model": "numpy", "fastmath": _FASTMATH}


_I6, _I12, _I20, _I30, _I42, _I56, _I72, _I90 = (
    1.0 / 6.0,
    1.0 / 12.0,
    1.0 / 20.0,
    1.0 / 30.0,
    1.0 / 42.0,
    1.0 / 56.0,
    1.0 / 72.0,
    1.0 / 90.0,
)


@njit(**_LEAF)
def _sincos(x):
    """(sin x, cos x), by their Taylor series (exact to rounding) for |x| < 0.05 rad."""
    if abs(x) < 0.05:
        x2 = x * x
        s = x * (1.0 - x2 * _I6 * (1.0 - x2 * _I20 * (1.0 - x2 * _I42 * (1.0 - x2 * _I72))))
        c = 1.0 - x2 * 0.5 * (
            1.0 - x2 * _I12 * (1.0 - x2 * _I30 * (1.0 - x2 * _I56 * (1.0 - x2 * _I90)))
        )
        return s, c
    return math.sin(x), math.cos(x)


@njit(**_LEAF)
def _add_signed(pos, neg, x):
    """(pos, neg) with x added to the sum of its sign.

    Mirror-image points contribute x and −x exactly; summed apart, they cancel exactly in
    pos + neg whatever order or fused multiply-add the compiler chose for the rest.
    """
    return pos + max(x, 0.0), neg + min(x, 0.0)


@njit(**_LEAF)
def _amplifier(u, i, umax, imax, slope, r):
    """Coil voltage [V] delivered for a command u [V] at current i [A].

    ``umax`` voltage limit [V], ``imax`` current limit [A], ``slope`` foldback gain [V/A],
    ``r`` coil resistance [Ω] (scalars, so that no parameter is re-read after a store).
    """
    hi = r * i + slope * (imax - i)
    lo = r * i - slope * (imax + i)
    if u > hi:
        u = hi
    if u < lo:
        u = lo
    if u > umax:
        u = umax
    if u < -umax:
        u = -umax
    return u


@njit(**_INLINE)
def _magnets(X, d_in, dd_in, row, stage, has_rail, mc, c, wm, Q, full):
    """Kinematics and magnet quantities at state X.

    Q[0:6] = generalised magnet + contact force, Q[6] = power into the contacts [W],
    Q[7] = power the rails' motion feeds into the magnets [W]. One loop over the magnets
    as columns (``mc``, :attr:`~magguide.sim.plant.PlantModel.columns`: each magnet's
    point, half and pull direction n), without branches or indirection, which the compiler
    vectorises: the rotation of the magnet's point, its gap, the gap's generalised direction
    ``G = nᵀ ∂u/∂q`` (the rate is ``−G·q̇``, the generalised force ``(F − F_c) G``).
    Against the loop point by point, then over each point's axes and their magnets through
    a CSR index (one rotation per point, not per magnet, but scalar): wall impact, thread
    time, best of 5 in 3 interleaved runs, load ≈ 2–3: digital ≈ 700 → 590 ns per step,
    continuous ≈ 885 → 760. Forming the digital controller's amplifiers and coils in this
    loop too (after the first stage, instead of :func:`_finish`'s pass) was slower:
    590 → ~800 ns per step. ``full`` (a literal
    at each call, so the branch compiles away): store every row of ``wm``; otherwise only
    the currents, which is all the later Runge–Kutta stages need.
    """
    sa, ca = _sincos(X[2])
    sb, cb = _sincos(X[3])
    st, ct = _sincos(X[4] + 0.5 * X[5])
    sm, cm = _sincos(X[4] - 0.5 * X[5])
    d0 = c[_C_DELTA0]
    rm_pm = c[_C_RM_PM]
    rm_gap = c[_C_RM_GAP]
    th_pm = c[_C_THETA_PM]
    inv_mu0a = c[_C_INV_MU0A]
    inv_n = 1.0 / c[_C_TURNS]
    backup = c[_C_BACKUP]
    kb = c[_C_KB]
    cbk = c[_C_CB]
    inv_pdepth = 1.0 / CONTACT_DAMPING_DEPTH
    x0 = X[0]
    x1 = X[1]
    v0 = X[6]
    v1 = X[7]
    v2 = X[8]
    v3 = X[9]
    v4 = X[10]
    v5 = X[11]
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    q3 = 0.0
    q4 = 0.0
    q5 = 0.0
    q2n = 0.0  # negative parts of the moments, see _add_signed
    q3n = 0.0
    q4n = 0.0
    q5n = 0.0
    p_contact = 0.0
    p_rail = 0.0
    for j in range(mc.shape[1]):
        r0 = mc[0, j]
        r1 = mc[1, j]
        r2 = mc[2, j]
        hs = mc[3, j]
        n0 = mc[4, j]
        n1 = mc[5, j]
        n2 = mc[6, j]
        top = hs > 0.0
        cp = ct if top else cm
        sp = st if top else sm
        # a = Rx r, b = Ry a, c = Rz b; u = t + c − r
        a1 = ca * r1 - sa * r2
        a2 = sa * r1 + ca * r2
        b0 = cb * r0 + sb * a2
        b2 = -sb * r0 + cb * a2
        c0 = cp * b0 - sp * a1
        c1 = sp * b0 + cp * a1
        nu = n0 * (x0 + (c0 - r0)) + n1 * (x1 + (c1 - r1)) + n2 * (b2 - r2)
        # G = nᵀ ∂u/∂q: ∂u/∂α = Rz·Ry·(e_x × a), ∂u/∂β = Rz·(e_y × b), ∂u/∂ψ = e_z × c
        g2 = n0 * (cp * sb * a1 + sp * a2) + n1 * (sp * sb * a1 - cp * a2) + n2 * (cb * a1)
        g3 = n0 * (cp * b2) + n1 * (sp * b2) - n2 * b0
        g4 = n1 * c0 - n0 * c1
        g5 = 0.5 * hs * g4
        vel = n0 * v0 + n1 * v1 + g2 * v2 + g3 * v3 + g4 * v4 + g5 * v5
        dl = d0 - nu
        ddl_car = -vel
        ddl = ddl_car
        rail_rate = 0.0
        if has_rail:
            dl += d_in[row, stage, j]
            rail_rate = dd_in[row, stage, j]
            ddl += rail_rate
        phi = X[12 + j]
        th = phi * (rm_pm + rm_gap * dl) - th_pm
        f = phi * phi * inv_mu0a
        pen = backup - dl
        # damping ramps in over the first CONTACT_DAMPING_DEPTH of penetration
        ramp = min(max(pen * inv_pdepth, 0.0), 1.0)
        fcj = max(kb * pen - cbk * ramp * ddl, 0.0) if pen > 0.0 else 0.0
        net = f - fcj
        p_contact += fcj * ddl_car
        p_rail += f * rail_rate
        wm[_W_CUR, j] = th * inv_n
        if full:
            wm[_W_DELTA, j] = dl
            wm[_W_DDELTA, j] = ddl
            wm[_W_THETA, j] = th
            wm[_W_FORCE, j] = f
            wm[_W_FC, j] = fcj
        # generalised force: Q = Σ (F − F_c) G
        q0 += net * n0
        q1 += net * n1
        q2, q2n = _add_signed(q2, q2n, net * g2)
        q3, q3n = _add_signed(q3, q3n, net * g3)
        q4, q4n = _add_signed(q4, q4n, net * g4)
        q5, q5n = _add_signed(q5, q5n, net * g5)
    Q[0] = q0
    Q[1] = q1
    Q[2] = q2 + q2n
    Q[3] = q3 + q3n
    Q[4] = q4 + q4n
    Q[5] = q5 + q5n
    Q[6] = p_contact
    Q[7] = p_rail


@njit(**_LEAF)
def _measure(wm, pairs, d0, y, o):
    """y[o:o+ny] = (s, ṡ, Θd) from the magnet quantities."""
    npair = pairs.shape[0]
    for k in range(npair):
        jp = pairs[k, 0]
        y[o + k] = d0 - wm[_W_DELTA, jp]
        y[o + npair + k] = -wm[_W_DDELTA, jp]
        y[o + 2 * npair + k] = wm[_W_THETA, jp] - wm[_W_THETA, pairs[k, 1]]


@njit(**_LEAF)
def _measure_extended(X, wm, Q, fq, pairs, c, snz, body, seg, acc, sin, srow, y, qa):
    """y[3·np:] = (s_neg, accelerometers, ρ·s_mid, inputs) at state X (see the layout above).

    ``s_neg = δ_neg − δ0`` (the negative magnet's gap; ``s_mid = (s + s_neg)/2`` is the
    pair's position between its two rail faces). An accelerometer at car point r (half h)
    with horizontal axis e reads its specific force ``e·ü(r) + g·(α·e_y − β·e_x)``: ü from
    ``q̈ = M⁻¹ (Q_magnets + Q_ext − K_s q − C_s q̇)`` at the state (q̈ does not depend on
    the voltage about to be applied) through the small-angle Jacobian, and gravity through
    the tilt. The velocity-quadratic terms (gyroscopic, centripetal; < 1e-6 m/s² here) are
    left out. ``fq``: Q_ext at the sample (:func:`_external_force`); ``qa`` a work array of
    6. Called at the samples only, as an ordinary function (not inlined: it would add its
    code to the step loop of every digital run).
    """
    npair = pairs.shape[0]
    d0 = c[_C_DELTA0]
    o_neg = 3 * npair
    for k in range(npair):
        y[o_neg + k] = wm[_W_DELTA, pairs[k, 1]] - d0
    for m in range(6):
        qa[m] = Q[m] + fq[m]
    for e in range(snz.shape[0]):
        m = int(snz[e, 0])
        l = int(snz[e, 1])
        qa[m] -= snz[e, 2] * X[l] + snz[e, 3] * X[6 + l]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    a5 = 0.0
    for l in range(6):
        f = qa[l]
        a0 += body[seg, _B_MINV + l] * f
        a1 += body[seg, _B_MINV + 6 + l] * f
        a2 += body[seg, _B_MINV + 12 + l] * f
        a3 += body[seg, _B_MINV + 18 + l] * f
        a4 += body[seg, _B_MINV + 24 + l] * f
        a5 += body[seg, _B_MINV + 30 + l] * f
    o_acc = 4 * npair
    nacc = acc.shape[0]
    for i in range(nacc):
        rx = acc[i, 0]
        ry = acc[i, 1]
        rz = acc[i, 2]
        psi = a4 + 0.5 * acc[i, 3] * a5  # ψ̈ of the half
        ux = a0 + a3 * rz - psi * ry
        uy = a1 + psi * rx - a2 * rz
        ex = acc[i, 4]
        ey = acc[i, 5]
        y[o_acc + i] = ex * ux + ey * uy + acc[i, 7] * (X[2] * ey - X[3] * ex)
    rho = sin[srow, 0]
    o_s = o_acc + nacc
    for k in range(npair):
        y[o_s + k] = rho * 0.5 * (y[k] + y[o_neg + k])
    o_in = o_s + npair
    for m in range(sin.shape[1] - 1):
        y[o_in + m] = sin[srow, 1 + m]


@njit(**_LEAF)
def _magnet_command(Upair, mag, j):
    """Voltage command [V] of magnet j from the pair voltages Upair [V]."""
    return mag[j, 3] * Upair[int(mag[j, 2])]


@njit(**_LEAF)
def _magnet_commands(Upair, mag, wm):
    """wm[_W_UCMD] = every magnet's voltage command [V] (held between digital samples)."""
    for j in range(mag.shape[0]):
        wm[_W_UCMD, j] = _magnet_command(Upair, mag, j)


# The controller products stay dense, row by row (the compiler vectorises each row): through
# the nonzeros (CSR; 126 of the 360 entries of the 10 kHz controller, 333 of 2070 of the
# comfort controller) the wall impact took 667 → 752 ns per step digital and 883 → 1097
# continuous, and 590 → ~715 digital with four partial sums per row. Alone, (x_c, y) times
# the 10 kHz controller's 12 × 24 takes 44 ns dense, 118 ns by CSR, 61 ns by columns; the
# comfort controller's 30 × 63: 207, 324, 318 ns (padding the rows to 64 columns: 160–197).


@njit(**_INLINE)
def _row_dot(A, r, v):
    """Row r of matrix A times v (the first ``len(v)`` columns: ``ctl`` may carry limits)."""
    s = 0.0
    for e in range(v.shape[0]):
        s += A[r, e] * v[e]
    return s


@njit(**_INLINE)
def _finish(
    X, fq, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz, body, seg, wm, Q, v, K,
    kr,
):  # fmt: skip
    """Controller (continuous), amplifiers, coils, mechanics and power accumulators.

    ``fq``: the external generalised force at this stage (:func:`_external_force`).

    ``v`` is the controller's work vector (x_c, y, U_sat − U); the controller matrix ``ctl``
    is dense with rows (x_c update, pair voltages). ``Q`` comes from :func:`_magnets`
    (generalised force, contact and rail power).
    """
    nmag = mag.shape[0]
    npair = pairs.shape[0]
    ny = 3 * npair  # continuous controllers measure the basic vector only
    if continuous:
        for m in range(nxc):
            v[m] = X[ixc + m]
        _measure(wm, pairs, c[_C_DELTA0], v, nxc)
        for k in range(npair):
            Upair[k] = _row_dot(ctl, nxc + k, v)
    inv_n = 1.0 / c[_C_TURNS]
    res = c[_C_RES]
    umax = c[_C_UMAX]
    imax = c[_C_IMAX]
    slope = c[_C_SLOPE]
    p_in = 0.0
    p_coil = 0.0
    for j in range(nmag):
        i = wm[_W_CUR, j]
        if continuous:  # formed here: a separate pass over wm cost the kernel 15 %
            u = _magnet_command(Upair, mag, j)
            wm[_W_UCMD, j] = u
        else:
            u = wm[_W_UCMD, j]  # held between samples, set by _magnet_commands
        ue = _amplifier(u, i, umax, imax, slope, res)
        wm[_W_UEFF, j] = ue
        K[kr, 12 + j] = (ue - res * i) * inv_n
        p_in += ue * i
        p_coil += res * i * i
    if continuous:
        for k in range(npair):
            ue_p = wm[_W_UEFF, pairs[k, 0]]
            ue_n = wm[_W_UEFF, pairs[k, 1]]
            v[nxc + ny + k] = 0.5 * (ue_p - ue_n) - Upair[k]
        lc = nxc + ny + npair  # state limits, if ctl has the column: hold at the bound
        for m in range(nxc):
            rate = _row_dot(ctl, m, v)
            if lc < ctl.shape[1]:
                xm = X[ixc + m]
                if (xm >= ctl[m, lc] and rate > 0.0) or (xm <= -ctl[m, lc] and rate < 0.0):
                    rate = 0.0
            K[kr, ixc + m] = rate
    # gyroscopic terms of the two halves (0 top, 1 bottom)
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    g5 = 0.0
    for h in range(2):
        hs = 1.0 - 2.0 * h
        w0 = X[8]
        w1 = X[9]
        w2 = X[10] + 0.5 * hs * X[11]
        s0 = body[seg, _B_S + 3 * h]
        s1 = body[seg, _B_S + 3 * h + 1]
        s2 = body[seg, _B_S + 3 * h + 2]
        # ω × S, then ω × (ω × S)
        e0 = w1 * s2 - w2 * s1
        e1 = w2 * s0 - w0 * s2
        e2 = w0 * s1 - w1 * s0
        f0 = w1 * e2 - w2 * e1
        f1 = w2 * e0 - w0 * e2
        o = _B_I + 9 * h
        l0 = body[seg, o] * w0 + body[seg, o + 1] * w1 + body[seg, o + 2] * w2
        l1 = body[seg, o + 3] * w0 + body[seg, o + 4] * w1 + body[seg, o + 5] * w2
        l2 = body[seg, o + 6] * w0 + body[seg, o + 7] * w1 + body[seg, o + 8] * w2
        t0 = w1 * l2 - w2 * l1
        t1 = w2 * l0 - w0 * l2
        t2 = w0 * l1 - w1 * l0
        g0 += f0
        g1 += f1
        g2 += t0
        g3 += t1
        g4 += t2
        g5 += 0.5 * hs * t2
    Q[0] -= g0
    Q[1] -= g1
    Q[2] -= g2
    Q[3] -= g3
    Q[4] -= g4
    Q[5] -= g5
    p_gyro = g0 * X[6] + g1 * X[7] + g2 * X[8] + g3 * X[9] + g4 * X[10] + g5 * X[11]
    p_ext = 0.0
    p_damp = 0.0
    for m in range(6):
        qm = fq[m]
        p_ext += qm * X[6 + m]
        Q[m] += qm
    for e in range(snz.shape[0]):
        m = int(snz[e, 0])
        l = int(snz[e, 1])
        cv = snz[e, 3] * X[6 + l]
        Q[m] -= snz[e, 2] * X[l] + cv
        p_damp += X[6 + m] * cv
    for m in range(6):
        K[kr, m] = X[6 + m]
        s = 0.0
        for l in range(6):
            s += body[seg, _B_MINV + 6 * m + l] * Q[l]
        K[kr, 6 + m] = s
    K[kr, iacc + 0] = p_in
    K[kr, iacc + 1] = p_coil
    K[kr, iacc + 2] = p_ext
    K[kr, iacc + 3] = p_damp
    K[kr, iacc + 4] = Q[6]
    K[kr, iacc + 5] = p_gyro
    K[kr, iacc + 6] = Q[7]


@njit(**_INLINE)
def _sample(y, noise, srow, has_noise, sens, yf, xc, ctl, cend, Upair, wm, pairs, c, v):
    """One digital controller update from the true measurement y.

    ``sens`` (3, ny): first-order filter coefficient and quantisation step per channel, and
    ``sens[2, 0] > 0`` if any filter or quantisation is on; ``v`` the work vector
    (x_c, y). The anti-windup term Bw (U_sat − U) is added only for pairs whose amplifiers
    limit.
    """
    ny = y.shape[0]
    nxc = xc.shape[0]
    npair = Upair.shape[0]
    for m in range(nxc):
        v[m] = xc[m]
    if has_noise or sens[2, 0] > 0.0:
        for m in range(ny):
            w = y[m]
            if has_noise:
                w += noise[srow, m]
            a = sens[0, m]
            if a > 0.0:
                yf[m] = a * yf[m] + (1.0 - a) * w
                w = yf[m]
            qs = sens[1, m]
            if qs > 0.0:
                w = qs * math.floor(w / qs + 0.5)
            v[nxc + m] = w
    else:  # ideal sensors
        for m in range(ny):
            v[nxc + m] = y[m]
    # one pass over all rows: x_c(k+1) without anti-windup (v holds x_c(k)) and U, each row
    # up to its last nonzero column (cend). The comfort controller's output rows end at
    # column 24 of 63: 851 → ~800 ns per step. Skipping the leading zeros as well (ranges
    # that start inside the row) was no faster (~800): a loop that does not start at 0 only
    # vectorises with unsigned indices, and the short ranges cost their overhead.
    nout = nxc + ny
    for r in range(nxc + npair):
        s = 0.0
        for e in range(cend[r]):
            s += ctl[r, e] * v[e]
        if r < nxc:
            xc[r] = s
        else:
            Upair[r - nxc] = s
    umax = c[_C_UMAX]
    imax = c[_C_IMAX]
    slope = c[_C_SLOPE]
    res = c[_C_RES]
    for k in range(npair):
        up = _amplifier(Upair[k], wm[_W_CUR, pairs[k, 0]], umax, imax, slope, res)
        un = _amplifier(-Upair[k], wm[_W_CUR, pairs[k, 1]], umax, imax, slope, res)
        du = 0.5 * (up - un) - Upair[k]
        if du != 0.0:  # anti-windup, only while the pair's amplifiers limit
            for m in range(nxc):
                xc[m] += ctl[m, nout + k] * du
    lc = nout + npair
    if lc < ctl.shape[1]:  # state limits (the zero-power offset limit)
        for m in range(nxc):
            xc[m] = min(max(xc[m], -ctl[m, lc]), ctl[m, lc])


_EDGE = 1e-9
"""Stage times sit this fraction of a step inside the step (right and left limits at its
edges), as :func:`magguide.sim.layout.stage_times` puts them."""


@njit(**_LEAF)
def _piece(lo, hi, t, pieces):
    """Index of the last piece in [lo, hi) starting at or before t (lo − 1 if none).

    Searched afresh at every call, linearly for a few pieces, by bisection for a long
    table: a pointer kept between calls would need a store in the step loop, after which
    the compiler reloads around it (~25 ns per step).
    """
    if hi - lo <= 8:
        i = lo - 1
        while i + 1 < hi and t >= pieces[i + 1, 0]:
            i += 1
        return i
    a = lo - 1  # pieces[a] starts at or before t (a = lo − 1: before all)
    b = hi  # pieces[b] starts after t (b = hi: after all)
    while b - a > 1:
        m = (a + b) // 2
        if t >= pieces[m, 0]:
            a = m
        else:
            b = m
    return a


@njit(**_INLINE)
def _external_force(qext, row, stage, t, pieces, ptr, units):
    """Q_ext at time t (a 6-tuple): ``qext[row, stage]`` (unless ``qext`` is empty: inputs
    given on the stage times, e.g. a travel's motor forces) plus the piecewise-linear force
    columns, column c being ``pieces[ptr[c]:ptr[c + 1]]`` (rows: start, value, slope; zero
    before the first) times ``units[c]``. Returned as scalars, not stored in a work array
    (a store here cost the step loop ~25 ns).
    """
    q0 = q1 = q2 = q3 = q4 = q5 = 0.0
    if qext.shape[0] > 0:
        q0 = qext[row, stage, 0]
        q1 = qext[row, stage, 1]
        q2 = qext[row, stage, 2]
        q3 = qext[row, stage, 3]
        q4 = qext[row, stage, 4]
        q5 = qext[row, stage, 5]
    for col in range(ptr.shape[0] - 1):
        lo = ptr[col]
        i = _piece(lo, ptr[col + 1], t, pieces)
        if i >= lo:
            val = pieces[i, 1] + pieces[i, 2] * (t - pieces[i, 0])
            q0 += val * units[col, 0]
            q1 += val * units[col, 1]
            q2 += val * units[col, 2]
            q3 += val * units[col, 3]
            q4 += val * units[col, 4]
            q5 += val * units[col, 5]
    return (q0, q1, q2, q3, q4, q5)


# The stage helpers take the arrays one by one: reading them from the KernelModel or
# ChunkInputs tuples inside the step loop made numba count references to them there
# (measured: 1843 instead of 813 ns per step); _chunk unpacks the tuples once.


@njit(**_INLINE)
def _stage(
    X, qext, d_in, dd_in, row, stage, t, fpieces, fptr, funits, continuous, dims,
    Upair, ctl, mc, mag, pairs, c, snz, body, seg, wm, Q, v, K, kr, full,
):  # fmt: skip
    """Full right-hand side K[kr] = f(X) at time t (continuous controller inside, digital
    held), with the inputs of stage ``stage`` of row ``row``; ``dims`` = (ixc, nxc, iacc).

    ``full``: fill every row of ``wm`` (the continuous controller measures from them).
    """
    ixc, nxc, iacc = dims
    fq = _external_force(qext, row, stage, t, fpieces, fptr, funits)
    _magnets(X, d_in, dd_in, row, stage, d_in.shape[0] > 0, mc, c, wm, Q, full)
    _finish(
        X, fq, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz, body, seg, wm, Q, v, K,
        kr,
    )  # fmt: skip


@njit(**_LEAF)
def _join_loads(X, seg, k, seg_start, body, qd):
    """The mass segment of step k; when a load joins, q̇ ← jump·q̇ (M q̇ conserved)."""
    while seg + 1 < seg_start.shape[0] and k >= seg_start[seg + 1]:
        seg += 1
        for m in range(6):
            s = 0.0
            for l in range(6):
                s += body[seg, _B_JUMP + 6 * m + l] * X[6 + l]
            qd[m] = s
        for m in range(6):
            X[6 + m] = qd[m]
    return seg


@njit(**_LEAF)
def _gaps_open(wm):
    """Whether every gap is > 0 (False also for a NaN gap)."""
    gmin = wm[_W_DELTA, 0]
    for j in range(wm.shape[1]):
        if wm[_W_DELTA, j] < gmin:
            gmin = wm[_W_DELTA, j]
    return gmin > 0.0


@njit(**_INLINE)
def _track_events(k, wm, umax, backup, flags, extremes, events, istate):
    """Touchdown and saturation transitions of step k, and the per-step extremes.

    The common case, no transition, is one pass without branches (the compiler vectorises
    it: 50 → ~15 ns per step); transitions are then recorded in a second pass.
    """
    changed = 0
    for j in range(wm.shape[1]):
        dl = wm[_W_DELTA, j]
        ue = wm[_W_UEFF, j]
        extremes[0, j] = min(extremes[0, j], dl)
        extremes[1, j] = max(extremes[1, j], abs(wm[_W_CUR, j]))
        extremes[2, j] = max(extremes[2, j], abs(ue))
        changed |= _event_bits(dl, wm[_W_UCMD, j], ue, umax, backup) ^ flags[j]
    if changed == 0:
        return
    for j in range(wm.shape[1]):
        state = _event_bits(wm[_W_DELTA, j], wm[_W_UCMD, j], wm[_W_UEFF, j], umax, backup)
        for kind in range(3):
            on = (state >> kind) & 1
            if on != (flags[j] >> kind) & 1:
                ne = istate[_I_NEV]
                if ne < events.shape[0]:
                    events[ne, 0] = k
                    events[ne, 1] = j
                    events[ne, 2] = kind
                    events[ne, 3] = on
                    istate[_I_NEV] = ne + 1
                else:
                    istate[_I_DROPPED] += 1
        flags[j] = state


@njit(**_LEAF)
def _event_bits(dl, uc, ue, umax, backup):
    """Bits of a magnet's state: 1 touchdown, 2 voltage command beyond the limit, 4 the
    delivered voltage differs from the clipped command (current limit)."""
    uclip = min(max(uc, -umax), umax)
    return (
        int(dl < backup) | (int(abs(uc) > umax) << 1) | (int(abs(uclip - ue) > 1e-9 * umax) << 2)
    )


@njit(**_LEAF)
def _write_row(out, r, X, wm, iacc, Upair):
    """Output row r (the layout of :class:`~magguide.sim.layout.OutputLayout`)."""
    nmag = wm.shape[1]
    for m in range(12):
        out[r, m] = X[m]
    o = 12
    for j in range(nmag):
        out[r, o + j] = X[12 + j]
        out[r, o + nmag + j] = wm[_W_DELTA, j]
        out[r, o + 2 * nmag + j] = wm[_W_CUR, j]
        out[r, o + 3 * nmag + j] = wm[_W_UEFF, j]
        out[r, o + 4 * nmag + j] = wm[_W_FORCE, j]
        out[r, o + 5 * nmag + j] = wm[_W_FC, j]
    o += 6 * nmag
    for m in range(N_ACC):
        out[r, o + m] = X[iacc + m]
    o += N_ACC
    for m in range(Upair.shape[0]):
        out[r, o + m] = Upair[m]


@njit(**_INLINE)
def _stage_state(X, Xs, K, kr, h, heun):
    """The state of Runge–Kutta stage kr: X itself, then ``X + h/2·K0``, ``X + h·(2K1 − K0)``
    (Kutta's third order); with ``heun`` X itself, then ``X + h·K0``."""
    if kr == 0:
        return X
    nx = X.shape[0]
    if heun:
        for m in range(nx):
            Xs[m] = X[m] + h * K[0, m]
    elif kr == 1:
        for m in range(nx):
            Xs[m] = X[m] + 0.5 * h * K[0, m]
    else:
        for m in range(nx):
            Xs[m] = X[m] + h * (2.0 * K[1, m] - K[0, m])
    return Xs


@njit(**_INLINE)
def _combine(X, K, h, heun):
    """Kutta's third-order Runge–Kutta step from the stage derivatives: X ← X(t + h).

    ``X + h/6·(K0 + 4K1 + K2)`` with stages at the step's start, midpoint and end (the
    inputs' stage times; :func:`_stage_state`). Against the classical RK4 (one more
    right-hand side, ~140 ns per 100 µs step; the digital wall impact 904 → 755 ns per step)
    the gaps differ by < 4e-11 m on the wall impact and the eccentric load, continuous and
    digital. With ``heun``, Heun's second-order step ``X + h/2·(K0 + K1)`` (stages at the
    start and the end): one right-hand side less, the digital wall impact 496 → 368 ns per
    step and the continuous one 691 → 470 (best of 60 interleaved calls), with gaps within
    1.2e-8 m of the tight reference instead of 7.7e-11 m. Returns whether the new state is
    finite.
    """
    total = 0.0
    if heun:
        for m in range(X.shape[0]):
            xn = X[m] + (0.5 * h) * (K[0, m] + K[1, m])
            total += xn
            X[m] = xn
    else:
        for m in range(X.shape[0]):
            xn = X[m] + (h / 6.0) * (K[0, m] + 4.0 * K[1, m] + K[2, m])
            total += xn
            X[m] = xn
    return math.isfinite(total)  # a NaN or inf anywhere makes the sum non-finite


@njit(**_INLINE)
def _chunk(continuous, model, state, work, inputs, out):
    """Advance the steps of one chunk (and, if final, evaluate the outputs at its end).

    ``model``, ``state``, ``work``, ``inputs``: :class:`~magguide.sim.layout.KernelModel`,
    :class:`~magguide.sim.layout.KernelState`, :class:`~magguide.sim.layout.KernelWork`,
    :class:`~magguide.sim.layout.ChunkInputs`; ``inputs.grid`` (int64): k0, n_steps, final,
    n_sub, n_out, continuous, ixc, nxc, iacc, sample0, stages (3 Kutta's RK3, 2 Heun's
    method, whose second stage takes the inputs of the step's end); the step h is
    ``model.consts[_C_STEP]``. ``continuous`` is a compile-time constant (two kernels,
    :func:`run_chunk_continuous` and :func:`run_chunk_digital`, so that the dead controller
    path costs nothing). Returns the number of steps taken; ``state.istate`` carries the
    mass segment, the status, the events recorded in this chunk and the dropped ones.

    The three stages of a step run through one copy of the stage code (a loop): numba
    inlines a helper by copying its code, and the copies dominated the compile time (35 s
    with a copy for the first stage and one for the others, 18.6 s with one; measured with
    the same speed, 621 and 630 ns per step).
    """
    mc, mag, pairs, c, snz, seg_start, body, ctl = model[:8]
    sens, fpieces, fptr, funits, acc, cend = model[8:]
    X, xc, Upair, yf, istate, flags, extremes, events = state
    wm, Q, y, vw, K, Xs, qd_tmp = work
    grid, qext, d_in, dd_in, noise, has_noise, sin = inputs
    k0 = grid[0]
    n_steps = grid[1]
    final = grid[2] != 0
    n_sub = grid[3]
    n_out = grid[4]
    ixc = grid[6]
    nxc = grid[7]
    iacc = grid[8]
    sample0 = grid[9]
    heun = grid[10] == 2
    n_stages = 2 if heun else 3
    h = c[_C_STEP]
    umax = c[_C_UMAX]
    backup = c[_C_BACKUP]
    has_rail = d_in.shape[0] > 0
    npair = pairs.shape[0]
    extended = sens.shape[1] > 3 * npair  # controllers with extended measurements
    lc = nxc + 3 * npair + npair  # the state limits' column of ctl (continuous)
    limited = continuous and lc < ctl.shape[1]
    seg = istate[_I_SEG]
    n_total = n_steps + (1 if final else 0)
    taken = 0
    sub_count = k0 % n_sub
    sample_idx = k0 // n_sub
    out_count = k0 % n_out
    out_idx = k0 // n_out
    for it in range(n_total):
        k = k0 + it
        row = it if it < n_steps else n_steps - 1
        seg = _join_loads(X, seg, k, seg_start, body, qd_tmp)
        istate[_I_SEG] = seg
        last = it >= n_steps  # only the outputs at the end (the left limit of its inputs)
        for kr in range(1 if last else n_stages):
            S = _stage_state(X, Xs, K, kr, h, heun)
            stage = 2 if last or (heun and kr == 1) else kr
            if stage == 0:
                t = k * h + _EDGE * h
            elif stage == 1:
                t = (k + 0.5) * h
            elif last:
                t = k * h - _EDGE * h
            else:
                t = (k + 1.0) * h - _EDGE * h
            fq = _external_force(qext, row, stage, t, fpieces, fptr, funits)
            first = kr == 0  # at t_k: every magnet quantity, the sample, events and outputs
            full = first or continuous
            _magnets(S, d_in, dd_in, row, stage, has_rail, mc, c, wm, Q, full)
            if first:
                if not _gaps_open(wm):
                    istate[_I_STATUS] = STATUS_GAP
                    break
                if (not continuous) and sub_count == 0:
                    _measure(wm, pairs, c[_C_DELTA0], y, 0)
                    if extended:
                        _measure_extended(
                            S, wm, Q, fq, pairs, c, snz, body, seg, acc, sin,
                            sample_idx - sample0, y, qd_tmp,
                        )  # fmt: skip
                    srow = sample_idx - sample0 if has_noise else 0
                    _sample(
                        y, noise, srow, has_noise, sens, yf, xc, ctl, cend, Upair, wm, pairs, c,
                        vw,
                    )  # fmt: skip
                    _magnet_commands(Upair, mag, wm)
            _finish(
                S, fq, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz, body, seg, wm,
                Q, vw, K, kr,
            )  # fmt: skip
            if first:
                _track_events(k, wm, umax, backup, flags, extremes, events, istate)
                if out_count == 0:
                    _write_row(out, out_idx, X, wm, iacc, Upair)
        if last or istate[_I_STATUS] != STATUS_OK:
            break
        finite = _combine(X, K, h, heun)
        if limited:  # state limits: back onto them
            for m in range(nxc):
                X[ixc + m] = min(max(X[ixc + m], -ctl[m, lc]), ctl[m, lc])
        taken += 1
        if not finite:
            istate[_I_STATUS] = STATUS_NONFINITE
            break
        sub_count += 1
        if sub_count == n_sub:
            sub_count = 0
            sample_idx += 1
        out_count += 1
        if out_count == n_out:
            out_count = 0
            out_idx += 1
    return taken


@njit(**_STEP_JIT)
def run_chunk_continuous(model, state, work, inputs, out):
    """:func:`_chunk` with the continuous controller integrated with the plant."""
    return _chunk(True, model, state, work, inputs, out)


@njit(**_STEP_JIT)
def run_chunk_digital(model, state, work, inputs, out):
    """:func:`_chunk` with the sampled controller (updated at the samples, output held)."""
    return _chunk(False, model, state, work, inputs, out)


@njit(**_JIT)
def rhs_once(continuous, model, X, inputs, Upair, seg, t):
    """One evaluation of the right-hand side at time t (stage inputs row 0, stage 0); for
    tests."""
    mc, mag, pairs, c, snz, seg_start, body, ctl = model[:8]
    sens, fpieces, fptr, funits, acc, cend = model[8:]
    grid, qext, d_in, dd_in, noise, has_noise, sin = inputs
    nx = X.shape[0]
    npair = pairs.shape[0]
    ny = 3 * npair
    nxc = ctl.shape[0] - npair
    ixc = 12 + mag.shape[0]
    iacc = ixc + (nxc if continuous else 0)
    wm = np.zeros((8, mag.shape[0]))
    Q = np.zeros(8)
    v = np.zeros(nxc + ny + npair)
    K = np.zeros((3, nx))
    U = Upair.copy()
    if not continuous:
        _magnet_commands(U, mag, wm)
    dims = (ixc, nxc if continuous else 0, iacc)
    _stage(
        X, qext, d_in, dd_in, 0, 0, t, fpieces, fptr, funits, continuous, dims, U, ctl,
        mc, mag, pairs, c, snz, body, seg, wm, Q, v, K, 0, True,
    )  # fmt: skip
    return K[0].copy(), wm.copy(), U


@njit(**_JIT)
def measure_once(model, X, inputs, seg, t):
    """The true measurement vector y at state X and time t (stage inputs row 0, stage 0,
    per-sample inputs row 0), as the digital controller samples it; for tests."""
    mc, mag, pairs, c, snz, seg_start, body, ctl = model[:8]
    sens, fpieces, fptr, funits, acc, cend = model[8:]
    grid, qext, d_in, dd_in, noise, has_noise, sin = inputs
    ny = sens.shape[1]
    wm = np.zeros((8, mag.shape[0]))
    Q = np.zeros(8)
    y = np.zeros(ny)
    _magnets(X, d_in, dd_in, 0, 0, d_in.shape[0] > 0, mc, c, wm, Q, True)
    _measure(wm, pairs, c[_C_DELTA0], y, 0)
    if ny > 3 * pairs.shape[0]:
        fq = _external_force(qext, 0, 0, t, fpieces, fptr, funits)
        _measure_extended(X, wm, Q, fq, pairs, c, snz, body, seg, acc, sin, 0, y, np.zeros(6))
    return y


# -- travel profile (magguide.ride.travel.TravelProfile.state) ------------------------------


@njit(**_JIT)
def profile_state(knots, jerks, ks, t, z, v, a, jk):  # pragma: no cover - compiled
    """z, ż, z̈ and the jerk at times t of the jerk-limited profile (in place, 1-D).

    Segment k of ``knots`` (its start state ``ks[k]`` = (z, v, a), jerk ``jerks[k]``)
    holds t with ``τ = t − knots[k]`` clipped to the segment, before the first knot and
    after the last the car stands: :meth:`~magguide.ride.travel.TravelProfile.state`'s
    polynomials (its numpy twin ``_state_numpy`` takes τ³ from numpy's vectorised power,
    which differs from τ·τ·τ in the last bit). A moving pointer finds the segment, so
    times in order cost O(1) each. Measured: 20 001 times, numpy 0.5–0.7 ms, this 0.03 ms.
    """
    nk = knots.shape[0]
    k = 0
    for n in range(t.shape[0]):
        tn = t[n]
        if math.isnan(tn):  # as numpy: no position or speed, not moving
            z[n] = v[n] = math.nan
            a[n] = jk[n] = 0.0
            continue
        while k < nk - 2 and knots[k + 1] <= tn:
            k += 1
        while k > 0 and knots[k] > tn:
            k -= 1
        tau = min(max(tn - knots[k], 0.0), knots[k + 1] - knots[k])
        z0 = ks[k, 0]
        v0 = ks[k, 1]
        a0 = ks[k, 2]
        J = jerks[k]
        t2 = tau * tau
        z[n] = z0 + v0 * tau + a0 * t2 / 2 + J * (t2 * tau) / 6
        v[n] = v0 + a0 * tau + J * t2 / 2
        moving = tn >= knots[0] and tn < knots[nk - 1]
        a[n] = a0 + J * tau if moving else 0.0
        jk[n] = J if moving else 0.0


# -- measurement errors (magguide.model.sensors.NoiseStream) --------------------------------


@njit(**_JIT)
def noise_rows(white, live, rms, bias, drift_cols, knots, first, per, out):  # pragma: no cover
    """out[i] = errors of sample first + i: white noise, constant bias, held drift (float32).

    Channel m's white noise is ``white[i, live[m]]·rms[m]`` (``live[m] < 0``: none), then
    ``bias[m]`` is added, then the drift of channel ``drift_cols[c]``, knot
    ``⌊(first + i)·per + 1e-9⌋`` of ``knots`` (``per`` = sample time / knot spacing). Each
    term is added in float64 and rounded to float32, the rounding of the numpy slice
    operations this replaces (the same numbers to the bit). Measured on the comfort
    controller's 44 channels (26 noisy, 10 drifting) at 10 kHz: the numpy composition
    ~240 ns per sample, this ~25 ns.
    """
    n, nch = out.shape
    nd = drift_cols.shape[0]
    for i in range(n):
        for m in range(nch):
            o = live[m]
            w = np.float32(np.float64(white[i, o]) * rms[m]) if o >= 0 else np.float32(0.0)
            out[i, m] = np.float32(np.float64(w) + bias[m])
        if nd > 0:
            j = int(math.floor((first + i) * per + 1e-9))
            for c in range(nd):
                m = drift_cols[c]
                out[i, m] = np.float32(np.float64(out[i, m]) + knots[j, c])


# -- travel inputs (magguide.ride.compare) ------------------------------------------------


@njit(**_JIT)
def travel_inputs(z, v, staged, guides, X, C, jumps, motors, nmot, d, dd, Q):  # pragma: no cover
    """Gap offsets, their rates and the motor force at the heights z (rates v) of O.

    Guide j (row of ``guides``: height, sign, shift, n_intervals, n_joints, joint width)
    sees ``sign·e_j(z + height) − shift`` with rate ``sign·e_j'·v``; e_j is its face's
    profile, a piecewise polynomial (breakpoints ``X[j]``, coefficients ``C[j, i]`` of
    interval i, highest power first as in scipy's PPoly, end pieces extrapolating) plus smoothstep joint steps (``jumps[j]``: positions,
    offsets before, steps). Moving pointers find the intervals, so monotone heights (a run)
    cost O(1) per point; any order is correct. Motor i < nmot (row of ``motors``: phase,
    the generalised force per newton g_i; ``motors[0, 7:10]`` = mean, amplitude, wavenumber)
    adds ``(F_mean + F_amp·cos(k·z + φ_i))·g_i`` to Q, which starts from ``motors[0, 10:16]``
    (the static force).

    Point g goes to row g, stage 0 (direct), or on the half-step grid (``staged``) to stage
    1 of step (g−1)/2 (odd g), stage 0 of step g/2 and stage 2 of step g/2 − 1 (even g).
    """
    ng = guides.shape[0]
    k = C.shape[2]
    ip = np.zeros(ng, dtype=np.int64)
    jp = np.full(ng, -1, dtype=np.int64)
    mean = motors[0, 7]
    amp = motors[0, 8]
    wn = motors[0, 9]
    n_rows = d.shape[0]
    for n in range(z.shape[0]):
        if not staged:
            r0, s0, r1, s1 = n, 0, -1, 0
        elif n % 2 == 1:
            r0, s0, r1, s1 = (n - 1) // 2, 1, -1, 0
        else:
            r0, s0, r1, s1 = n // 2, 0, n // 2 - 1, 2
            if r0 >= n_rows:
                r0, s0, r1, s1 = r1, s1, -1, 0
        zn = z[n]
        vn = v[n]
        for j in range(ng):
            zz = zn + guides[j, 0]
            m = int(guides[j, 3])
            i = ip[j]
            while i < m - 1 and zz >= X[j, i + 1]:
                i += 1
            while i > 0 and zz < X[j, i]:
                i -= 1
            ip[j] = i
            dx = zz - X[j, i]
            e = 0.0
            de = 0.0
            for p in range(k):
                de = de * dx + e
                e = e * dx + C[j, i, p]
            nj = int(guides[j, 4])
            if nj > 0:
                width = guides[j, 5]
                inv_w = 1.0 / width
                zs = zz + 0.5 * width  # the smoothstep starts width/2 before a joint
                jj = jp[j]
                while jj < nj - 1 and zs >= jumps[j, 0, jj + 1]:
                    jj += 1
                while jj >= 0 and zs < jumps[j, 0, jj]:
                    jj -= 1
                jp[j] = jj
                if jj >= 0:
                    sm = (zz - jumps[j, 0, jj]) * inv_w + 0.5
                    if sm < 0.0:
                        sm = 0.0
                    if sm > 1.0:
                        sm = 1.0
                    e += jumps[j, 1, jj] + jumps[j, 2, jj] * sm * sm * (3.0 - 2.0 * sm)
                    de += jumps[j, 2, jj] * 6.0 * sm * (1.0 - sm) * inv_w
            val = guides[j, 1] * e - guides[j, 2]
            rate = guides[j, 1] * de * vn
            d[r0, s0, j] = val
            dd[r0, s0, j] = rate
            if r1 >= 0:
                d[r1, s1, j] = val
                dd[r1, s1, j] = rate
        for c in range(6):
            Q[r0, s0, c] = motors[0, 10 + c]
        for i in range(nmot):
            f = mean + amp * math.cos(wn * zn + motors[i, 0])
            for c in range(6):
                Q[r0, s0, c] += f * motors[i, 1 + c]
        if r1 >= 0:
            for c in range(6):
                Q[r1, s1, c] = Q[r0, s0, c]


# -- roller guides (magguide.ride.rollerguide) --------------------------------------------


@njit(**_JIT)
def roller_recurrence(Phi, W, x0):  # pragma: no cover - compiled
    """States of ``x_{k+1} = Φ x_k + W_k`` from ``x0`` (the roller guides' exact
    discretisation, :mod:`magguide.ride.rollerguide`)."""
    n = W.shape[0] + 1
    X = np.empty((n, x0.size))
    X[0] = x0
    for k in range(n - 1):
        X[k + 1] = Phi @ X[k] + W[k]
    return X


def compile_ride_kernels() -> None:
    """Compile (or load from the cache) :func:`travel_inputs`, :func:`roller_recurrence`,
    :func:`profile_state` and :func:`noise_rows` for the argument types their callers pass,
    on arrays of one element."""
    z = np.zeros(1)
    profile_state(np.zeros(8), np.zeros(7), np.zeros((8, 3)), z, z.copy(), z.copy(), z.copy(),
                  z.copy())  # fmt: skip
    one = np.zeros((1, 1), dtype=np.float32)
    ints = np.zeros(1, dtype=np.int64)
    noise_rows(one, ints, z, z, ints, np.zeros((1, 1)), 0, 0.01, one.copy())
    guides = np.zeros((1, 6))
    out = np.zeros((1, 1, 1))
    travel_inputs(
        z, z, False, guides, np.zeros((1, 2)), np.zeros((1, 1, 4)), np.zeros((1, 3, 1)),
        np.zeros((1, 16)), 0, out, out.copy(), np.zeros((1, 1, 6)),
    )  # fmt: skip
    roller_recurrence(np.eye(1), np.zeros((1, 1)), np.zeros(1))
