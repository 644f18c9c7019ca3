"""Graded history of the dynamic Oseen convolution and the Basset force (issue 12):
``numerics.history = "graded"``. Compiled kernels; the fits are in :mod:`history`, the
coarsened samples in :mod:`graded_blocks`, the kernel tables in :mod:`kernel_tables`.

The sums over lags s >= h (the newest interval is implicit, :mod:`kernels`) are (appendix A,
eq. fd1)

    d_i(t) = -(1/rho_f) sum_{j != i} int H(xi_i(t) - xi_j(t'), t - t') . G_j(t') dt',
    I_i(t) = int w_i'(t') / sqrt(t - t') dt',

G_j = F_j^(1), xi the *frame position*: x in the lab frame (separation ``retarded``), x - X0(t)
e_y in the frame of the shaken liquid (``retarded-comoving``, X0 = int u0); ``current`` uses
xi_j(t) for every lag. The past positions are stored as xi, so that with the beads at rest
(lab) or carried by the liquid (co-moving) xi_j(t') = xi_j(t) and the retarded sum *is* the
current one to round-off (tests/physics/test_graded_history.py).

Three zones of lags, newest first (:func:`graded_blocks.cover`):

1. **Fine** (``fine`` intervals) and **blocks** of 2, 4, ... intervals, ``per_level`` per level,
   longest 2^cap_level intervals (<= ``cap_fraction`` T, so that a block resolves the
   oscillation of the separation and of the force): 2-point Gauss-Legendre in time on the
   linear reconstruction of force and position, the kernel H(r, s) pointwise from the tables.
   Error per block ~ (omega D)^4 / 4320, and ~ 0.014 (D/s)^4 from the s^(-3/2) decay of H
   (D/s <= 1/per_level). Measured on a trajectory of the tetrahedron (U/v_s = 250, lab frame):
   the period-mean disturbance within 1e-5 of the exact window sum.
2. **Far zone** (lags >= ``far_periods`` T, optional): H(R_bar - delta) about the source
   centre c_j (the mean frame position of bead j over the last period; R_bar = xi_i(t) - c_j,
   delta = xi_j(t') - c_j) to second order in delta,

       H(R_bar - delta) G ~ H G - delta_c d_c H G + 1/2 delta_c delta_d d_c d_d H G,

   with H = p(u) 1 - F(u) R R (u = r^2, F = q/r^2; smooth at r = 0) and p, dp/du, d2p/du2, F,
   dF/du, d2F/du2 fitted by K exponentials in s on [S0, t_end] for a table in u
   (:func:`history.far_oseen_exponentials`). The moments G, xi G, xi xi G of each bead are
   Markovian accumulators (30 per bead and exponential), recentred at c_j when evaluated.
   The remainder is third order in |delta| / sqrt(4 nu s); measured on the same trajectory
   beyond 4 T: 2e-5 of the period-mean disturbance (beyond 2 T: 7e-5). delta holds the
   frames' oscillation and the drift since t': in the lab frame the far zone starts where
   the liquid's displacement allows (declare.far_zone_periods; from 4 T it was off by 1.1 v_s
   at U/v_s = 500 on the tetrahedron, benchmarks/beads_graded.py far-zone). A window shorter
   than the run has a far zone only if it reaches graded_layout.FAR_WINDOW_BLOCKS cap blocks
   beyond its start (where it pays: benchmarks/beads_graded.py far-cost). The accumulators
   hold the intervals in the far zone and in the window: the one leaving the window (lag
   always W h, fixed weights) is subtracted at each step.
3. **Tail** (finite ``history_window`` only): the window scheme's model, the mean signal of
   the period before the window at the current separation (Basset: by parts).

The Basset memory has a cover of its own (graded_layout.basset_layout_for: the kernel
s^(-1/2) needs no expansion and has no length scale, so blocks of at most 8 intervals and from
BASSET_FAR = 64 intervals the exponential fit of :func:`history.far_basset_exponentials` on
[64 h, t_end]); at stage 0 of every step its intervals complete at t_n are summed at every
distinct stage offset in one pass, and a later stage adds only its part of the newest
interval (:func:`basset_disturbance`: exact, unlike an extrapolation, which is only
O(h^1.65) here because the sum is piecewise smooth in t). The dynamic Oseen sum is
evaluated at stage 0 every ``every`` steps (graded_layout.evaluation_every, about T/400) and
extrapolated quadratically from the last three evaluations to the other stages and steps
(the first three evaluations, and every stage with ``every_stage``, which only benchmarks and
tests force, are exact: :func:`swimhpc.beads.run.graded_every_stage`). With a window shorter
than the run only the window's lags [h, (n - m0) h] are extrapolated; the start
[t_m0, t_m0 + tau] of its oldest interval m0 and the tail beyond it are added exactly at each
stage (:func:`_stage_tail`): within a step the exact sum keeps the window's edge at t_m0, so
that piece, O(h) long, is part of the window, and extrapolating it with the rest (or giving
it to the tail model) moved v_n by 4.9e-3 v_s at a 0.5 T window, halving with dt (v_n
depends strongly on the window length there). The extrapolation error is then
~ (every h)^3 d_ttt: measured |dv_n| <= 5e-6 v_s against every stage on the tetrahedron at
dt = 1e-3 and 2.5e-4, the whole history and windows of 0.5 to 8 T (docs/beads.md, "When the
sums are evaluated").
"""

from __future__ import annotations

import math

import numpy as np

from swimhpc.beads import graded_blocks as gb
from swimhpc.beads.arguments import FarBasset, FarOseen, GradedBasset, GradedOseen, Layout
from swimhpc.beads import kernel_tables as kt
from swimhpc.beads.graded_layout import FAR_TERMS, MAX_OFFSETS, MOMENTS, basset_far_terms
from swimhpc.compiled import njit
from swimhpc.physics import shaking

#: moment layout of the far-zone accumulators (graded_layout.MOMENTS = 30): G (3), xi_c G_b
#: (9, 3c + b), and the symmetric xi_c xi_d G_b (18, 3 pair + b with pairs 00, 11, 22, 01, 02,
#: 12)
PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


# --- frame positions --------------------------------------------------------------------------

@njit(borrowing=True)
def frame_y(y, t, comoving):
    """The y coordinate in the frame of the separation at time t: y - X0(t) in the frame
    co-moving with the liquid (retarded-comoving; X0 = int_0^t u0, eq. flow), y in the lab."""
    if comoving is None:
        return y
    return y - shaking.displacement_at(t, comoving.amplitude, comoving.omega, comoving.eps)


@njit(borrowing=True)
def frame_positions(pos, t, comoving, out):
    """out[i] = the frame position of bead i at time t (frame_y; x and z unchanged)."""
    for i in range(pos.shape[0]):
        out[i, 0] = pos[i, 0]
        out[i, 1] = frame_y(pos[i, 1], t, comoving)
        out[i, 2] = pos[i, 2]


# --- the second-order Taylor contraction of the far zone ---------------------------------------

@njit(borrowing=True)
def taylor2(R, M0, M1, S, out, scale, work):
    """out += scale [H(R) M0 - sum_cb d_c H_ab M1_cb + 1/2 sum_cdb d_c d_d H_ab S_cdb] for
    H = p(u) 1 - F(u) R R, u = |R|^2; M1[c, b], S[pair(c, d), b] (PAIRS order). With vectors
    already summed over the exponentials, the coefficients may differ per moment: p, F with M0;
    pu, Fu, F with M1; pu, puu, F, Fu, Fuu with S -- each passed as the moment it multiplies
    (M0: (2, 3) = p M0, F M0; M1: (3, 3, 3) = pu M1, Fu M1, F M1; S: (5, 6, 3) = pu, puu, F,
    Fu, Fuu times S)."""
    Rx = R[0]
    Ry = R[1]
    Rz = R[2]
    # zeroth order: p G - F R (R.G)
    rg = Rx * M0[1, 0] + Ry * M0[1, 1] + Rz * M0[1, 2]
    v0 = M0[0, 0] - rg * Rx
    v1 = M0[0, 1] - rg * Ry
    v2 = M0[0, 2] - rg * Rz
    # first order V1 = 2 (R.M^pu) - 2 R (R.M^Fu.R) - [(M^F R) + R tr M^F]
    RM = work[0:3]
    MR = work[3:6]
    for a in range(3):
        RM[a] = Rx * M1[0, 0, a] + Ry * M1[0, 1, a] + Rz * M1[0, 2, a]
        MR[a] = M1[2, a, 0] * Rx + M1[2, a, 1] * Ry + M1[2, a, 2] * Rz
    rmr = 0.0
    for c in range(3):
        rmr += R[c] * (M1[1, c, 0] * Rx + M1[1, c, 1] * Ry + M1[1, c, 2] * Rz)
    tr = M1[2, 0, 0] + M1[2, 1, 1] + M1[2, 2, 2]
    V1 = work[6:9]
    for a in range(3):
        V1[a] = 2.0 * RM[a] - 2.0 * R[a] * rmr - (MR[a] + R[a] * tr)
    # second order V2 = 2 B(pu) + 4 A(puu) - [2 R (R.B(Fu)) + 4 R (R.A(Fuu))
    #                   + 4 (C(Fu) + R Dv(Fu)) + 2 E(F)]
    # with B_a = S_cca, A_a = R_c R_d S_cda, C_a = R_d R_b S_adb, Dv = R_d S_cdc, E_a = S_abb
    V2 = work[9:12]
    for a in range(3):
        V2[a] = 0.0
    for a in range(3):
        B_pu = S[0, 0, a] + S[0, 1, a] + S[0, 2, a]
        A_puu = (Rx * Rx * S[1, 0, a] + Ry * Ry * S[1, 1, a] + Rz * Rz * S[1, 2, a]
                 + 2.0 * (Rx * Ry * S[1, 3, a] + Rx * Rz * S[1, 4, a] + Ry * Rz * S[1, 5, a]))
        V2[a] += 2.0 * B_pu + 4.0 * A_puu
    rb = 0.0
    ra = 0.0
    dv = 0.0
    for b in range(3):
        rb += R[b] * (S[3, 0, b] + S[3, 1, b] + S[3, 2, b])
        ra += R[b] * (Rx * Rx * S[4, 0, b] + Ry * Ry * S[4, 1, b] + Rz * Rz * S[4, 2, b]
                      + 2.0 * (Rx * Ry * S[4, 3, b] + Rx * Rz * S[4, 4, b]
                               + Ry * Rz * S[4, 5, b]))
    # Dv = sum_{c,d} R_d S_{c d c} (Fu): S_{cdc} with component b = c
    for c in range(3):
        for d in range(3):
            dv += R[d] * S[3, _pair(c, d), c]
    for a in range(3):
        Ca = 0.0
        Ea = 0.0
        for d in range(3):
            for b in range(3):
                Ca += R[d] * R[b] * S[3, _pair(a, d), b]
            Ea += S[2, _pair(a, d), d]
        V2[a] -= 2.0 * R[a] * rb + 4.0 * R[a] * ra + 4.0 * (Ca + R[a] * dv) + 2.0 * Ea
    out[0] += scale * (v0 - V1[0] + 0.5 * V2[0])
    out[1] += scale * (v1 - V1[1] + 0.5 * V2[1])
    out[2] += scale * (v2 - V1[2] + 0.5 * V2[2])


@njit(inline="always")
def _pair(c, d):
    """Index of the symmetric pair (c, d) in PAIRS."""
    if c == d:
        return c
    lo = min(c, d)
    hi = max(c, d)
    if lo == 0:
        return 3 if hi == 1 else 4
    return 5


# --- storing the samples -----------------------------------------------------------------------

@njit(borrowing=True)
def _interval_moments(samples, frame, m, j, out):
    """Interval mean (trapezoid) of G, xi G, xi xi G of bead j over interval m."""
    L = samples.shape[0]
    for e in range(MOMENTS):
        out[e] = 0.0
    for end in range(2):
        s = (m + end) % L
        g = samples[s, j]
        x = frame[s, j]
        for b in range(3):
            out[b] += 0.5 * g[b]
            for c in range(3):
                out[3 + 3 * c + b] += 0.5 * x[c] * g[b]
            for q in range(6):
                c, d = PAIRS[q]
                out[12 + 3 * q + b] += 0.5 * x[c] * x[d] * g[b]


@njit(borrowing=True)
def _feed(acc, far, samples, frame, first, end, fk):
    """acc[k] += w_k(m) (moments of interval m) for the intervals m in [first, end), fk the
    weights w_k(end - 1) of the newest, w_k(m) = int over interval m of e^{-lambda_k (s - S0)}
    ds; older intervals by the recurrence w_k(m - 1) = w_k(m) e^{-lambda_k h} (one exp per
    exponential, not per interval). fk is overwritten."""
    nb = samples.shape[1]
    K = far.rates.shape[0]
    tmp = far.work[16:16 + MOMENTS]
    for m in range(end - 1, first - 1, -1):
        for j in range(nb):
            _interval_moments(samples, frame, m, j, tmp)
            for k in range(K):
                w = fk[k]
                for e in range(MOMENTS):
                    acc[k, j, e] += w * tmp[e]
        for k in range(K):
            fk[k] *= far.decay[k]


@njit(borrowing=True)
def _push_far(n, h, samples, frame, lay, far):
    """After the sample of step n: advance the far-zone sums to t_n, let the cap block that
    crossed the far boundary in and (finite window) take the interval that left the window
    out -- its lag is always W h, so its weights far.leave are fixed; the running sum of the
    last period's positions for the centre."""
    if far is None:
        return
    nb = samples.shape[1]
    L = samples.shape[0]
    K = far.rates.shape[0]
    m_out = n - 1 - lay.window
    for k in range(K):
        e = far.decay[k]
        for j in range(nb):
            for q in range(MOMENTS):
                far.sums[k, j, q] *= e
    fk = far.work[64:]
    old = gb.far_boundary(n, lay)
    new = gb.far_boundary(n + 1, lay)
    if new > old:
        lag_end = (n - new) * h
        for k in range(K):
            fk[k] = far.weight[k] * math.exp(-far.rates[k] * (lag_end - far.start))
        _feed(far.sums, far, samples, frame, old, new, fk)
    if m_out >= 0 and m_out < new:
        for k in range(K):
            fk[k] = -far.leave[k]
        _feed(far.sums, far, samples, frame, m_out, m_out + 1, fk)
    s = n % L
    for j in range(nb):
        for d in range(3):
            far.centre[j, d] += frame[s, j, d]
    if n >= lay.period:
        s_old = (n - lay.period) % L
        for j in range(nb):
            for d in range(3):
                far.centre[j, d] -= frame[s_old, j, d]


@njit(borrowing=True)
def push_oseen(n, h, t0, pos, samples, graded):
    """Store the frame position of step n (the force is already in samples), complete the
    blocks that end at step n, update the far zone."""
    lay = graded.layout
    frame = graded.frame
    s = n % frame.shape[0]
    frame_positions(pos, t0 + n * h, graded.comoving, frame[s])
    if n >= 2 and n % 2 == 0:
        gb.push_linear(n, h, samples, gb.G_MEAN, graded.blocks, lay)
        gb.push_linear(n, h, frame, gb.X_MEAN, graded.blocks, lay)
        gb.complete_levels(n, h, graded.blocks, lay)
    _push_far(n, h, samples, frame, lay, graded.far)


@njit(borrowing=True)
def push_basset(n, h, samples, graded):
    """The slip of step n is in samples: blocks of the slip derivative, the far zone."""
    lay = graded.layout
    if n >= 2 and n % 2 == 0:
        gb.push_derivative(n, h, samples, graded.blocks, lay)
        gb.complete_levels(n, h, graded.blocks, lay)
    _push_basset_far(n, h, samples, lay, graded.far)


@njit(borrowing=True)
def _push_basset_far(n, h, samples, lay, far):
    """As _push_far for the slip derivative (the interval leaving the window: far.leave)."""
    if far is None:
        return
    nb = samples.shape[1]
    m_out = n - 1 - lay.window
    for k in range(far.rates.shape[0]):
        e = far.decay[k]
        for j in range(nb):
            for d in range(3):
                far.sums[k, j, d] *= e
    old = gb.far_boundary(n, lay)
    new = gb.far_boundary(n + 1, lay)
    if new > old:
        _feed_slip(far, samples, old, new, (n - new) * h, h)
    if m_out >= 0 and m_out < new:
        L = samples.shape[0]
        a = samples[m_out % L]
        b = samples[(m_out + 1) % L]
        for k in range(far.rates.shape[0]):
            w = far.leave[k]
            for j in range(nb):
                for d in range(3):
                    far.sums[k, j, d] -= w * (b[j, d] - a[j, d])


@njit(borrowing=True)
def _feed_slip(far, samples, first, end, lag_end, h):
    """far.sums[k] += w_k(m) (w_{m+1} - w_m) for the intervals m in [first, end), lag_end the
    lag of the newer end of interval end - 1; older intervals by the recurrence
    w_k(m - 1) = w_k(m) e^{-lambda_k h} (one exp per exponential, as _feed)."""
    L = samples.shape[0]
    nb = samples.shape[1]
    for k in range(far.rates.shape[0]):
        w = far.weight[k] * math.exp(-far.rates[k] * (lag_end - far.start)) / h
        e = far.decay[k]
        for m in range(end - 1, first - 1, -1):
            a = samples[m % L]
            b = samples[(m + 1) % L]
            for j in range(nb):
                for d in range(3):
                    far.sums[k, j, d] += w * (b[j, d] - a[j, d])
            w *= e


# --- the near zones: fine intervals and blocks, 2-point Gauss in time -----------------------

NODE_X, NODE_Y, NODE_Z, NODE_GX, NODE_GY, NODE_GZ, NODE_INV, NODE_W = range(8)
#: the work rows of the node array (graded_layout.NODE_ROWS in all): separation, 1/r^2,
#: table fraction and index, Y, the four table values of psi_p and of psi_q
W_RX, W_INV_R2, W_U, W_K, W_Y, W_P, W_Q = 8, 11, 12, 13, 14, 15, 19


@njit(inline="always")
def _put(nodes, q, x, y, z, gx, gy, gz, s, w, two_nu):
    """Node q: source position, force, 1/sqrt(4 nu s) and weight x (4 nu s)^(-3/2)."""
    inv = 1.0 / math.sqrt(2.0 * two_nu * s)
    nodes[NODE_X, q] = x
    nodes[NODE_Y, q] = y
    nodes[NODE_Z, q] = z
    nodes[NODE_GX, q] = gx
    nodes[NODE_GY, q] = gy
    nodes[NODE_GZ, q] = gz
    nodes[NODE_INV, q] = inv
    nodes[NODE_W, q] = w * inv * inv * inv


@njit(borrowing=True)
def _straddle(lo, hi, h, samples, j, mean, slope):
    """Mean and slope moment of samples[:, j] (piecewise linear) over intervals [lo, hi)."""
    L = samples.shape[0]
    D = (hi - lo) * h
    tc = 0.5 * (lo + hi) * h
    for d in range(3):
        mean[d] = 0.0
        slope[d] = 0.0
    for m in range(lo, hi):
        tm = (m + 0.5) * h
        a = samples[m % L, j]
        b = samples[(m + 1) % L, j]
        for d in range(3):
            mean[d] += 0.5 * h * (a[d] + b[d])
            slope[d] += h * (tm - tc) * 0.5 * (a[d] + b[d]) + h * h * (b[d] - a[d]) / 12.0
    for d in range(3):
        mean[d] /= D
        slope[d] *= 12.0 / (D * D * D)


@njit(borrowing=True)
def _nodes_of(j, n, tau, h, nu, lo, count, pieces, samples, frame, blocks, lay, current,
              here, nodes, scratch):
    """The quadrature nodes of bead j's past over the cover (time t_n + tau); with current,
    every node's source position is here[j] (the current separation). Returns the number of
    nodes."""
    two_nu = 2.0 * nu
    L = samples.shape[0]
    t = n * h + tau
    q = 0
    gm = scratch[0:3]
    gs = scratch[3:6]
    xm = scratch[6:9]
    xs = scratch[9:12]
    for k in range(count):
        level = pieces[k, 0]
        first = pieces[k, 1]
        end = pieces[k, 2]
        if level == 0:
            b = first % L
            for m in range(first, end):
                a = b
                b = a + 1 if a + 1 < L else 0
                for side in range(2):
                    f = 0.5 - GAUSS_OFFSET if side == 0 else 0.5 + GAUSS_OFFSET
                    s = t - (m + f) * h
                    x0 = frame[a, j, 0] + f * (frame[b, j, 0] - frame[a, j, 0])
                    x1 = frame[a, j, 1] + f * (frame[b, j, 1] - frame[a, j, 1])
                    x2 = frame[a, j, 2] + f * (frame[b, j, 2] - frame[a, j, 2])
                    if current:
                        x0 = here[j, 0]
                        x1 = here[j, 1]
                        x2 = here[j, 2]
                    _put(nodes, q, x0, x1, x2,
                         samples[a, j, 0] + f * (samples[b, j, 0] - samples[a, j, 0]),
                         samples[a, j, 1] + f * (samples[b, j, 1] - samples[a, j, 1]),
                         samples[a, j, 2] + f * (samples[b, j, 2] - samples[a, j, 2]),
                         s, 0.5 * h, two_nu)
                    q += 1
            continue
        if first < lo:
            _straddle(lo, end, h, samples, j, gm, gs)
            _straddle(lo, end, h, frame, j, xm, xs)
            start = lo
        else:
            blk = blocks[level, pieces[k, 3]]
            for d in range(3):
                gm[d] = blk[j, gb.G_MEAN, d]
                gs[d] = blk[j, gb.G_SLOPE, d]
                xm[d] = blk[j, gb.X_MEAN, d]
                xs[d] = blk[j, gb.X_SLOPE, d]
            start = first
        D = (end - start) * h
        tc = 0.5 * (start + end) * h
        for side in range(2):
            off = -GAUSS_OFFSET * D if side == 0 else GAUSS_OFFSET * D
            x0 = xm[0] + xs[0] * off
            x1 = xm[1] + xs[1] * off
            x2 = xm[2] + xs[2] * off
            if current:
                x0 = here[j, 0]
                x1 = here[j, 1]
                x2 = here[j, 2]
            _put(nodes, q, x0, x1, x2, gm[0] + gs[0] * off, gm[1] + gs[1] * off,
                 gm[2] + gs[2] * off, t - (tc + off), 0.5 * D, two_nu)
            q += 1
    return q


GAUSS_OFFSET = gb.GAUSS


@njit(fastmath=True, error_model="numpy", borrowing=True)
def _pair_nodes(xi, yi, zi, nodes, count, psi_p, psi_q):
    """sum over the nodes of weight H(x_i - x_node, s) . g_node, the kernel interpolated in
    the tables psi_p, psi_q (kernel_tables; the potential dipole beyond FAR_Y). Three passes
    over the rows WORK.. of ``nodes``: separations and table positions (square roots and
    divisions, vectorised), the table gathers (scalar loads: the compiler does not vectorise
    gathers on this machine), the cubic interpolation and the sum (vectorised): 11 ns per
    node and pair in-kernel (benchmarks/beads_graded.py parts); called from Python 13-15
    against 19-22 for the single scalar loop (benchmarks/RESULTS.md)."""
    sc = kt.POINTS / kt.FAR_Y
    top = kt.POINTS - 0.5
    for q in range(count):
        rx = xi - nodes[NODE_X, q]
        ry = yi - nodes[NODE_Y, q]
        rz = zi - nodes[NODE_Z, q]
        r2 = rx * rx + ry * ry + rz * rz
        Y = math.sqrt(r2) * nodes[NODE_INV, q]
        x = min(Y * sc, top) + 2.0
        kf = math.floor(x)
        nodes[W_RX, q] = rx
        nodes[W_RX + 1, q] = ry
        nodes[W_RX + 2, q] = rz
        nodes[W_INV_R2, q] = 1.0 / r2
        nodes[W_U, q] = x - kf
        nodes[W_K, q] = kf
        nodes[W_Y, q] = Y
    for q in range(count):
        k = np.int64(nodes[W_K, q])
        for c in range(4):
            nodes[W_P + c, q] = psi_p[k - 1 + c]
            nodes[W_Q + c, q] = psi_q[k - 1 + c]
    ax = 0.0
    ay = 0.0
    az = 0.0
    for q in range(count):
        u = nodes[W_U, q]
        f0 = nodes[W_P, q]
        f1 = nodes[W_P + 1, q]
        f2 = nodes[W_P + 2, q]
        f3 = nodes[W_P + 3, q]
        pp = f1 + u * (0.5 * (f2 - f0) + u * (f0 - 2.5 * f1 + 2.0 * f2 - 0.5 * f3
                                              + u * (1.5 * (f1 - f2) + 0.5 * (f3 - f0))))
        f0 = nodes[W_Q, q]
        f1 = nodes[W_Q + 1, q]
        f2 = nodes[W_Q + 2, q]
        f3 = nodes[W_Q + 3, q]
        pq = f1 + u * (0.5 * (f2 - f0) + u * (f0 - 2.5 * f1 + 2.0 * f2 - 0.5 * f3
                                              + u * (1.5 * (f1 - f2) + 0.5 * (f3 - f0))))
        Y = nodes[W_Y, q]
        dipole = -0.25 / (math.pi * Y * Y * Y)
        far = Y >= kt.FAR_Y
        pp = dipole if far else pp
        pq = 3.0 * dipole if far else pq
        w = nodes[NODE_W, q]
        gx = nodes[NODE_GX, q]
        gy = nodes[NODE_GY, q]
        gz = nodes[NODE_GZ, q]
        rx = nodes[W_RX, q]
        ry = nodes[W_RX + 1, q]
        rz = nodes[W_RX + 2, q]
        p = pp * w
        proj = pq * w * (rx * gx + ry * gy + rz * gz) * nodes[W_INV_R2, q]
        ax += p * gx - proj * rx
        ay += p * gy - proj * ry
        az += p * gz - proj * rz
    return ax, ay, az


# --- the far zone ------------------------------------------------------------------------------

@njit(borrowing=True)
def _far_sum(far, factor, centre_count, here, current, out, scale):
    """out[i] += scale sum_j sum_k (second-order Taylor about c_j) of the far-zone moments,
    the accumulators advanced by ``factor`` (K,) to the evaluation time. With current, the
    expansion point is the current position xi_j(t) and only the zeroth moment is kept (the
    kernel at the current separation)."""
    nb = here.shape[0]
    K = far.rates.shape[0]
    mom = far.moments
    work = far.work
    A = work[16:16 + MOMENTS]
    centres = far.centres
    for j in range(nb):
        for d in range(3):
            centres[j, d] = here[j, d] if current else far.centre[j, d] / centre_count
        c0 = centres[j, 0]
        c1_ = centres[j, 1]
        c2_ = centres[j, 2]
        for k in range(K):
            for e in range(MOMENTS):
                A[e] = factor[k] * far.sums[k, j, e]
            for b in range(3):
                mom[j, b, k] = A[b]
                mom[j, 3 + b, k] = A[3 + b] - c0 * A[b]
                mom[j, 6 + b, k] = A[6 + b] - c1_ * A[b]
                mom[j, 9 + b, k] = A[9 + b] - c2_ * A[b]
                for q in range(6):
                    a1, a2 = PAIRS[q]
                    ca = c0 if a1 == 0 else (c1_ if a1 == 1 else c2_)
                    cb = c0 if a2 == 0 else (c1_ if a2 == 1 else c2_)
                    mom[j, 12 + 3 * q + b, k] = (A[12 + 3 * q + b] - ca * A[3 + 3 * a2 + b]
                                                 - cb * A[3 + 3 * a1 + b] + ca * cb * A[b])
            if current:
                for e in range(3, MOMENTS):
                    mom[j, e, k] = 0.0
    coef = far.coef
    U = coef.shape[0]
    cf = far.cf
    M0 = far.m0
    M1 = far.m1
    S = far.s2
    R = work[48:51]
    for i in range(nb):
        for j in range(nb):
            if i == j:
                continue
            for d in range(3):
                R[d] = here[i, d] - centres[j, d]
            u = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
            x = min(u / far.du, U - 1.000001)
            iu = int(x)
            fr = x - iu
            for f in range(6):
                for k in range(K):
                    cf[f, k] = (1.0 - fr) * coef[iu, f, k] + fr * coef[iu + 1, f, k]
            _far_moment_sums(cf, mom, j, K, M0, M1, S)
            taylor2(R, M0, M1, S, out[i], scale, work)


@njit(fastmath=True, borrowing=True)
def _far_moment_sums(cf, mom, j, K, M0, M1, S):
    """The exponential sums of the moments with the six radial coefficients (p, p_u, p_uu, F,
    F_u, F_uu = rows 0..5 of cf): M0 = (p, F) x G; M1 = (p_u, F_u, F) x delta G; S = (p_u,
    p_uu, F, F_u, F_uu) x delta delta G."""
    for b in range(3):
        a0 = 0.0
        a1 = 0.0
        for k in range(K):
            g = mom[j, b, k]
            a0 += cf[0, k] * g
            a1 += cf[3, k] * g
        M0[0, b] = a0
        M0[1, b] = a1
    for e in range(9):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for k in range(K):
            g = mom[j, 3 + e, k]
            a0 += cf[1, k] * g
            a1 += cf[4, k] * g
            a2 += cf[3, k] * g
        M1[0, e // 3, e % 3] = a0
        M1[1, e // 3, e % 3] = a1
        M1[2, e // 3, e % 3] = a2
    for e in range(18):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        a4 = 0.0
        for k in range(K):
            g = mom[j, 12 + e, k]
            a0 += cf[1, k] * g
            a1 += cf[2, k] * g
            a2 += cf[3, k] * g
            a3 += cf[4, k] * g
            a4 += cf[5, k] * g
        q = e // 3
        b = e % 3
        S[0, q, b] = a0
        S[1, q, b] = a1
        S[2, q, b] = a2
        S[3, q, b] = a3
        S[4, q, b] = a4


# --- the sums ----------------------------------------------------------------------------------

@njit(inline="always")
def _interval_into(rx, ry, rz, sa, sb, nu, gx, gy, gz, scale, out_i, table):
    """out_i += scale int_sa^sb H(r, s) ds . g (tabulated antiderivative; the window scheme's
    interval weight)."""
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    bpa, bqa = kt.beta(r / math.sqrt(4.0 * nu * sa), table)
    bpb, bqb = kt.beta(r / math.sqrt(4.0 * nu * sb), table)
    c = scale / (2.0 * nu * r)
    P = (bpb - bpa) * c
    Q = (bqb - bqa) * c
    proj = (rx * gx + ry * gy + rz * gz) / (r * r)
    out_i[0] += P * gx - Q * proj * rx
    out_i[1] += P * gy - Q * proj * ry
    out_i[2] += P * gz - Q * proj * rz


@njit(borrowing=True)
def _single_interval(m, frac, lag_a, lag_b, nu, samples, frame, here, current, scale, out,
                     table):
    """The part [t_m, t_m + frac h] of interval m of every source bead, lags [lag_a, lag_b]:
    the mean force and position of that part (linear between the samples)."""
    L = samples.shape[0]
    s1 = m % L
    s2 = (m + 1) % L
    f = 0.5 * frac
    nb = here.shape[0]
    for j in range(nb):
        gx = samples[s1, j, 0] + f * (samples[s2, j, 0] - samples[s1, j, 0])
        gy = samples[s1, j, 1] + f * (samples[s2, j, 1] - samples[s1, j, 1])
        gz = samples[s1, j, 2] + f * (samples[s2, j, 2] - samples[s1, j, 2])
        px = frame[s1, j, 0] + f * (frame[s2, j, 0] - frame[s1, j, 0])
        py = frame[s1, j, 1] + f * (frame[s2, j, 1] - frame[s1, j, 1])
        pz = frame[s1, j, 2] + f * (frame[s2, j, 2] - frame[s1, j, 2])
        if current:
            px = here[j, 0]
            py = here[j, 1]
            pz = here[j, 2]
        for i in range(nb):
            if i != j:
                _interval_into(here[i, 0] - px, here[i, 1] - py, here[i, 2] - pz, lag_a,
                               lag_b, nu, gx, gy, gz, scale, out[i], table)


@njit(borrowing=True)
def oseen_sum(n, tau, after_push, h, t0, nu, rho_f, pos, samples, graded, tail_count,
              tail_force, out):
    """out = d^hist at t = t_n + tau: -(1/rho_f) sum_j int_{lags >= h} H . G. after_push: the
    samples of step n are stored (Runge-Kutta stages > 0). tail_count, tail_force: the window
    scheme's tail sums (count, summed force of the period before the window; count 0: none)."""
    for i in range(out.shape[0]):
        for d in range(3):
            out[i, d] = 0.0
    if n < 1:
        return
    lay = graded.layout
    nb = pos.shape[0]
    scale = -1.0 / rho_f
    here = graded.here
    frame_positions(pos, t0 + n * h + tau, graded.comoving, here)
    m0 = max(0, n - 1 - lay.window)
    fb = gb.far_boundary(n + 1 if after_push else n, lay)
    lo = max(m0, fb)
    pieces = graded.pieces
    count = gb.cover(n, lo, lay, pieces)
    nodes = graded.nodes
    psi_p = graded.table[0]
    psi_q = graded.table[1]
    scratch = graded.scratch
    for j in range(nb):
        nq = _nodes_of(j, n, tau, h, nu, lo, count, pieces, samples, graded.frame,
                       graded.blocks, lay, graded.current, here, nodes, scratch)
        for i in range(nb):
            if i == j:
                continue
            ax, ay, az = _pair_nodes(here[i, 0], here[i, 1], here[i, 2], nodes, nq,
                                     psi_p, psi_q)
            out[i, 0] += scale * ax
            out[i, 1] += scale * ay
            out[i, 2] += scale * az
    if after_push:
        # the part [t_(n-1), t_(n-1) + tau] of interval n - 1: lags [h, h + tau]
        _single_interval(n - 1, tau / h, h, h + tau, nu, samples, graded.frame, here,
                         graded.current, scale, out, graded.table)
    if fb > m0:
        _oseen_far(n, tau, after_push, h, nu, n - 1 - lay.window, samples, graded, graded.far,
                   scale, out)
    _oseen_tail(n * h + tau, (n - m0) * h + tau, here, tail_count, tail_force, nu, scale,
                graded.table, out)


@njit(borrowing=True)
def _oseen_tail(t, lag, here, tail_count, tail_force, nu, scale, table, out):
    """out += the window scheme's tail, lags [lag, t] (mean force of the period before the
    window, current separation ``here``); nothing without a tail (count 0)."""
    if lag >= t or tail_count <= 0.0:
        return
    nb = here.shape[0]
    for j in range(nb):
        gx = tail_force[j, 0] / tail_count
        gy = tail_force[j, 1] / tail_count
        gz = tail_force[j, 2] / tail_count
        for i in range(nb):
            if i != j:
                _interval_into(here[i, 0] - here[j, 0], here[i, 1] - here[j, 1],
                               here[i, 2] - here[j, 2], lag, t, nu, gx, gy, gz, scale,
                               out[i], table)


@njit(borrowing=True)
def _oseen_far(n, tau, after_push, h, nu, m_out, samples, graded, far, scale, out):
    """The far zone's part of oseen_sum (nothing without a far zone)."""
    if far is None:
        return
    here = graded.here
    K = far.rates.shape[0]
    factor = far.work[64:64 + K]
    for k in range(K):
        factor[k] = math.exp(-far.rates[k] * tau) if after_push else far.decay[k]
    count_c = min(n + 1 if after_push else n, graded.layout.period)
    _far_sum(far, factor, count_c, here, graded.current, out, scale)
    if after_push and m_out >= 0:
        # the window's oldest interval m_out = n - 1 - W left the far zone's sums at this
        # step's push (_push_far)
        _single_interval(m_out, 1.0, (n - m_out - 1) * h + tau, (n - m_out) * h + tau, nu,
                         samples, graded.frame, here, graded.current, scale, out, graded.table)


@njit(borrowing=True)
def _remember(past, past_t, t, value):
    """Keep ``value`` (n, 3) at time t as the newest of the last three evaluations."""
    for i in range(value.shape[0]):
        for d in range(3):
            past[0, i, d] = past[1, i, d]
            past[1, i, d] = past[2, i, d]
            past[2, i, d] = value[i, d]
    past_t[0] = past_t[1]
    past_t[1] = past_t[2]
    past_t[2] = t


@njit(borrowing=True)
def _extrapolate(past, past_t, t, out):
    """out = the quadratic Lagrange extrapolation to t of the last three evaluations."""
    a = past_t[0]
    b = past_t[1]
    c = past_t[2]
    la = (t - b) * (t - c) / ((a - b) * (a - c))
    lb = (t - a) * (t - c) / ((b - a) * (b - c))
    lc = (t - a) * (t - b) / ((c - a) * (c - b))
    for i in range(out.shape[0]):
        for d in range(3):
            out[i, d] = la * past[0, i, d] + lb * past[1, i, d] + lc * past[2, i, d]


@njit(borrowing=True)
def oseen_disturbance(n, tau, stage, h, t0, nu, rho_f, pos, samples, graded, tail_count,
                      tail_force, out):
    """d^hist at stage ``stage`` (t = t_n + tau). The graded sum is evaluated at t_n when n is
    a multiple of graded.every (stage 0) and kept with its time in graded.past; any other
    time is the quadratic Lagrange extrapolation from the last three evaluations. The first
    3 every steps (and every step with every_stage) evaluate exactly at every stage."""
    m = graded.every
    if stage == 0 and n % m == 0:
        # the window's part only: the tail is added exactly at every stage (below)
        oseen_sum(n, 0.0, False, h, t0, nu, rho_f, pos, samples, graded, 0.0,
                  tail_force, out)
        _remember(graded.past, graded.past_t, n * h, out)
        _stage_tail(n, 0.0, h, t0, nu, rho_f, pos, samples, graded, tail_count, tail_force,
                    out)
        return
    if graded.every_stage or n < 3 * m:
        oseen_sum(n, tau, stage != 0, h, t0, nu, rho_f, pos, samples, graded, tail_count,
                  tail_force, out)
        return
    _extrapolate(graded.past, graded.past_t, n * h + tau, out)
    _stage_tail(n, tau, h, t0, nu, rho_f, pos, samples, graded, tail_count, tail_force,
                out)


@njit(borrowing=True)
def _stage_tail(n, tau, h, t0, nu, rho_f, pos, samples, graded, tail_count, tail_force, out):
    """out += what a window shorter than the run adds at t_n + tau to the extrapolated sum of
    its lags [h, (n - m0) h]: the start [t_m0, t_m0 + tau] of its oldest interval m0 (the
    window's edge stays at t_m0 during a step, as in oseen_sum) and the tail beyond it, from
    the positions ``pos`` of that stage."""
    m0 = max(0, n - 1 - graded.layout.window)
    if m0 == 0:
        return
    here = graded.here
    frame_positions(pos, t0 + n * h + tau, graded.comoving, here)
    scale = -1.0 / rho_f
    edge = (n - m0) * h
    if tau > 0.0:
        _single_interval(m0, tau / h, edge, edge + tau, nu, samples, graded.frame, here,
                         graded.current, scale, out, graded.table)
    _oseen_tail(n * h + tau, edge + tau, here, tail_count, tail_force, nu, scale, graded.table,
                out)


# --- Basset --------------------------------------------------------------------------------------

@njit(inline="always")
def _sqrt_gap(a, b):
    """sqrt(a) - sqrt(b) without cancellation (a >= b >= 0)."""
    return (a - b) / (math.sqrt(a) + math.sqrt(b))


@njit(borrowing=True)
def basset_sum(n, tau, after_push, h, samples, w0, graded, tail_count, tail_slip, out):
    """out = int_0^{t-h} w'(t') / sqrt(t - t') dt' at t = t_n + tau (no jump term): the fine
    intervals, blocks and far zone of the slip derivative, the window scheme's tail.
    after_push: the slip of step n is stored and pushed (Runge-Kutta stages > 0)."""
    offs = graded.one_offset
    offs[0] = tau
    _basset_sums(n, after_push, offs, h, samples, w0, graded, tail_count, tail_slip,
                 out.reshape((1, out.shape[0], 3)))


@njit(borrowing=True)
def _basset_tail(t, m0, h, samples, w0, tail_count, tail_slip, out):
    """out += the window scheme's tail [0, t_m0] by parts, with the mean slip wbar of the
    period before t_m0 (nothing without a window or a tail, m0 = 0 or count 0)."""
    if m0 <= 0 or tail_count <= 0.0:
        return
    L = samples.shape[0]
    sc = 1.0 / math.sqrt(t - m0 * h)
    st = 1.0 / math.sqrt(t)
    for i in range(out.shape[0]):
        for d in range(3):
            wbar = tail_slip[i, d] / tail_count
            out[i, d] += (samples[m0 % L, i, d] - wbar) * sc + (wbar - w0[i, d]) * st


@njit(borrowing=True)
def basset_disturbance(n, tau, stage, h, samples, w0, graded, tail_count, tail_slip, out):
    """I_i at stage ``stage`` (t = t_n + tau). At stage 0 the sum over the intervals complete
    at t_n (m <= n - 2; from the window's oldest, m0, on) is taken at every distinct stage
    offset in one pass (:func:`_basset_sums`); a later stage adds to its offset's sum
    only the part [t_(n-1), t_(n-1) + tau] of interval n - 1, whose end sample the push after
    stage 0 stored. This is the sum of every stage (:func:`basset_sum`) up to where the far
    zone's boundary falls within the step (the intervals that enter it at this step's push
    stay in the blocks); every_stage forces basset_sum at every stage."""
    if graded.every_stage:
        basset_sum(n, tau, stage != 0, h, samples, w0, graded, tail_count, tail_slip, out)
        return
    if stage == 0:
        _basset_sums(n, False, graded.offsets, h, samples, w0, graded, tail_count, tail_slip,
                     graded.stage_sums)
    k = graded.stage_index[stage]
    acc = graded.stage_sums[k]
    for i in range(out.shape[0]):
        for d in range(3):
            out[i, d] = acc[i, d]
    if stage != 0 and n >= 1 and tau > 0.0:
        _newest_part(n, tau, h, samples, out)


@njit(borrowing=True)
def _newest_part(n, tau, h, samples, out):
    """out += the part [t_(n-1), t_(n-1) + tau] of interval n - 1 (lags [h, h + tau]; w'
    constant on it, its end sample w_n stored by the push after stage 0)."""
    L = samples.shape[0]
    wpart = 2.0 * _sqrt_gap(h + tau, h) / h
    for i in range(out.shape[0]):
        for d in range(3):
            out[i, d] += (samples[n % L, i, d] - samples[(n - 1) % L, i, d]) * wpart


@njit(borrowing=True)
def _basset_sums(n, after_push, offs, h, samples, w0, graded, tail_count, tail_slip, out):
    """out[k] = the sum over lags >= h at t = t_n + offs[k], for every offset k in one pass
    over the cover and the samples (the loads shared, the kernel weights per offset): the
    fine intervals, blocks, far zone and tail; after_push, also the part
    [t_(n-1), t_(n-1) + tau] of interval n - 1 (the slip of step n stored and pushed: the far
    zone's sums are then at t_n, without the window's oldest interval). Before the push the
    sums cover the intervals complete at t_n (basset_disturbance's stage sums)."""
    S = offs.shape[0]
    nb = samples.shape[1]
    for k in range(S):
        for i in range(nb):
            for d in range(3):
                out[k, i, d] = 0.0
    if n < 1:
        return
    lay = graded.layout
    L = samples.shape[0]
    tn = n * h
    m0 = max(0, n - 1 - lay.window)
    fb = gb.far_boundary(n + 1 if after_push else n, lay)
    lo = max(m0, fb)
    pieces = graded.pieces
    count = gb.cover(n, lo, lay, pieces)
    nodes = graded.nodes
    index = graded.index
    q = 0
    for p in range(count):
        level = pieces[p, 0]
        first = pieces[p, 1]
        end = pieces[p, 2]
        if level == 0:
            s1 = first % L
            for m in range(first, end):
                s0 = s1
                s1 = s0 + 1 if s0 + 1 < L else 0
                a = samples[s1]
                b = samples[s0]
                for k in range(S):
                    tau = offs[k]
                    wgt = 2.0 * _sqrt_gap((n - m) * h + tau, (n - m - 1) * h + tau) / h
                    for i in range(nb):
                        for d in range(3):
                            out[k, i, d] += wgt * (a[i, d] - b[i, d])
            continue
        start = lo if first < lo else first
        D = (end - start) * h
        tc = 0.5 * (start + end) * h
        if first < lo:
            for k in range(S):
                for side in range(2):
                    off = -gb.GAUSS * D if side == 0 else gb.GAUSS * D
                    _straddle_derivative(start, end, h, samples, off,
                                         0.5 * D / math.sqrt(tn + offs[k] - (tc + off)),
                                         out[k])
            continue
        for side in range(2):
            off = -gb.GAUSS * D if side == 0 else gb.GAUSS * D
            nodes[0, q] = tn - (tc + off)
            nodes[1, q] = 0.5 * D
            nodes[2, q] = off
            index[q, 0] = level
            index[q, 1] = pieces[p, 3]
            q += 1
    _basset_nodes_at(q, nodes, index, graded.blocks, offs, out)
    for k in range(S):
        tau = offs[k]
        if after_push:
            _newest_part(n, tau, h, samples, out[k])
        if fb > m0:
            _basset_far(n, tau, after_push, h, n - 1 - lay.window, samples, graded.far, out[k])
        _basset_tail(tn + tau, m0, h, samples, w0, tail_count, tail_slip, out[k])


@njit(fastmath=True, borrowing=True)
def _basset_nodes_at(count, nodes, index, blocks, offs, out):
    """out[k] += sum over the block nodes of weight / sqrt(lag + offs[k]) (mean + slope
    offset) of w', for every offset k (weights first: vectorised square roots)."""
    S = offs.shape[0]
    for k in range(S):
        for q in range(count):
            nodes[3 + k, q] = nodes[1, q] / math.sqrt(nodes[0, q] + offs[k])
    nb = out.shape[1]
    for q in range(count):
        blk = blocks[index[q, 0], index[q, 1]]
        off = nodes[2, q]
        for i in range(nb):
            for d in range(3):
                v = blk[i, gb.W_MEAN, d] + blk[i, gb.W_SLOPE, d] * off
                for k in range(S):
                    out[k, i, d] += nodes[3 + k, q] * v


@njit(borrowing=True)
def _stage_factors(far, tau):
    """The row of the two-slot cache far.factors whose first K entries are e^{-lambda_k tau}
    (a Runge-Kutta step has at most a few distinct stage offsets: RK4 h/2 twice, then h)."""
    K = far.rates.shape[0]
    F = far.factors
    key = tau + 1.0
    for r in range(2):
        if F[r, K] == key:
            return r
    # replace the slot not used last: slot 0 holds the newest entry
    for k in range(K + 1):
        F[1, k] = F[0, k]
    for k in range(K):
        F[0, k] = math.exp(-far.rates[k] * tau)
    F[0, K] = key
    return 0


@njit(borrowing=True)
def _basset_far(n, tau, after_push, h, m_out, samples, far, out):
    """The far zone's part of basset_sum (nothing without a far zone)."""
    if far is None:
        return
    nb = out.shape[0]
    L = samples.shape[0]
    # the sums are at t_n after the push (e^{-lambda tau}), at t_(n-1) before it
    # (e^{-lambda (h + tau)})
    before = not after_push and tau == 0.0
    fac = far.decay if before else far.factors[_stage_factors(far, tau)]
    for kk in range(far.rates.shape[0]):
        f = fac[kk] if after_push or before else fac[kk] * far.decay[kk]
        for i in range(nb):
            for d in range(3):
                out[i, d] += f * far.sums[kk, i, d]
    if after_push and m_out >= 0:
        # the window's oldest interval m_out = n - 1 - W left the far zone's sums at this
        # step's push (_push_basset_far)
        wgt = 2.0 * _sqrt_gap((n - m_out) * h + tau, (n - m_out - 1) * h + tau) / h
        for i in range(nb):
            for d in range(3):
                out[i, d] += wgt * (samples[(m_out + 1) % L, i, d] - samples[m_out % L, i, d])


@njit(borrowing=True)
def _straddle_derivative(lo, hi, h, samples, off, wk, out):
    """out += wk (mean + slope off) of w' (piecewise constant) over the intervals [lo, hi)."""
    L = samples.shape[0]
    D = (hi - lo) * h
    tc = 0.5 * (lo + hi) * h
    for i in range(out.shape[0]):
        for d in range(3):
            mean = (samples[hi % L, i, d] - samples[lo % L, i, d]) / D
            mom = 0.0
            for m in range(lo, hi):
                mom += ((m + 0.5) * h - tc) * (samples[(m + 1) % L, i, d]
                                               - samples[m % L, i, d])
            out[i, d] += wk * (mean + 12.0 / (D * D * D) * mom * off)


# --- construction (Python) ---------------------------------------------------------------------

def far_oseen(lay: Layout, buf: dict, dt: float, t_end: float, nu: float, r_max: float,
              terms: int = FAR_TERMS):
    """(FarOseen or None, fit error) on the buffers ``buf``."""
    from swimhpc.beads import history

    if lay.far == 0:
        return None, 0.0
    start = lay.far * dt
    lam, coef, du, err = history.far_oseen_exponentials(start, max(t_end, 2.0 * start), terms,
                                                        nu, r_max)
    weight = -np.expm1(-lam * dt) / lam
    far = FarOseen(decay=np.exp(-lam * dt), weight=weight, rates=lam, start=start,
                   coef=np.ascontiguousarray(coef), du=du, sums=buf["oseen_far_sums"],
                   leave=_leaving(weight, lam, lay, dt, start, 1.0),
                   centre=buf["oseen_far_centre"], moments=buf["oseen_far_moments"],
                   centres=buf["oseen_far_centres"], work=buf["oseen_far_work"],
                   cf=buf["oseen_far_cf"], m0=buf["oseen_far_m0"], m1=buf["oseen_far_m1"],
                   s2=buf["oseen_far_s2"])
    return far, err


def far_basset(lay: Layout, buf: dict, dt: float, t_end: float):
    """(FarBasset or None, fit error) on the buffers ``buf`` (graded_layout.basset_buffers of
    the same layout and run: basset_far_terms exponentials)."""
    from swimhpc.beads import history

    if lay.far == 0:
        return None, 0.0
    terms = basset_far_terms(lay, int(round(t_end / dt)))
    start = lay.far * dt
    lam, c, err = history.far_basset_exponentials(start, max(t_end, 2.0 * start), terms)
    weight = c * -np.expm1(-lam * dt) / lam
    far = FarBasset(decay=np.exp(-lam * dt), weight=weight, rates=lam, start=start,
                    sums=buf["basset_far_sums"], leave=_leaving(weight, lam, lay, dt, start, dt),
                    factors=buf["basset_far_factors"])
    return far, err


def _leaving(weight, lam, lay: Layout, dt: float, start: float, per: float) -> np.ndarray:
    """The far-zone weights of the interval leaving a window of lay.window intervals (lag
    W h at its newer end), divided by ``per`` (the Basset sums hold the slip difference over
    h); unused where the window is the whole run (nothing leaves)."""
    lag = lay.window * dt
    return weight * np.exp(-lam * np.maximum(lag - start, 0.0)) / per


def graded_oseen(lay: Layout, buf: dict, far, *, current: bool, comoving, every: int = 1,
                 every_stage: bool = False) -> GradedOseen:
    return GradedOseen(
        layout=lay, table=kt.tables(), frame=buf["oseen_frame"], blocks=buf["oseen_blocks"],
        past=buf["oseen_past"], past_t=buf["oseen_past_t"], pieces=buf["oseen_pieces"],
        nodes=buf["oseen_nodes"], here=buf["oseen_here"], scratch=buf["oseen_scratch"],
        every=int(every), current=bool(current), comoving=comoving,
        every_stage=bool(every_stage), far=far)


def graded_basset(lay: Layout, buf: dict, far, *, dt: float, stage_c,
                  every_stage: bool = False) -> GradedBasset:
    """``stage_c``: the integrator's stage times c_s in steps (run.TABLEAUX), whose
    distinct values are the offsets at which the sum is taken at stage 0."""
    c = [float(x) for x in stage_c]
    distinct = sorted(set(c))
    if len(distinct) > MAX_OFFSETS or distinct[0] != 0.0:
        raise ValueError(f"graded Basset history: stage times {c} (at most {MAX_OFFSETS} "
                         "distinct, the first 0)")
    return GradedBasset(layout=lay, blocks=buf["basset_blocks"],
                        offsets=np.array(distinct) * dt,
                        stage_index=np.array([distinct.index(x) for x in c], dtype=np.int64),
                        stage_sums=buf["basset_stage_sums"], pieces=buf["basset_pieces"],
                        nodes=buf["basset_nodes"], index=buf["basset_index"],
                        one_offset=buf["basset_one_offset"], far=far,
                        every_stage=bool(every_stage))
