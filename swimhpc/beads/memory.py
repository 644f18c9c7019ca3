"""Compiled memory kernels of the bead model: the Basset history integral and the dynamic
Oseen convolution over lags >= h (the newest interval is implicit, :mod:`swimhpc.beads.kernels`).

The schemes (``numerics.history``, module :mod:`swimhpc.beads.history` for the fits) enter
through the argument types (:mod:`swimhpc.beads.arguments`):

* ``full`` -- ``window`` and ``exponential`` are None: every stored interval;
* ``window`` -- a :class:`~swimhpc.beads.arguments.Window`: the last intervals exactly, the
  tail by the mean of the signal over the period before the window;
* ``exponential`` -- ``basset.exponential`` / ``oseen.exponential`` set: Markovian
  accumulators of the fitted exponentials;
* ``graded`` -- ``basset.graded`` / ``oseen.graded`` set (issue 12): fine intervals, blocks
  of 2, 4, ... intervals and a Markovian far zone (:mod:`swimhpc.beads.graded_history`); with
  a finite window (``window`` set) the window scheme's tail beyond it.

A scheme is an optional structure in ``arguments.py``, a function here that takes it as an
argument and starts with ``if part is None: return False``, tried before the sampled sum in
:func:`basset_integral` / :func:`oseen_disturbance`, and its update in :func:`push_basset` /
:func:`push_oseen`.

Samples of step m live in slot ``m % L`` of the sample buffers (L: the buffer length; the
full scheme keeps every step, the window scheme a ring, the exponential scheme the two newest).
"""

from __future__ import annotations

import math

from swimhpc.beads import graded_history
from swimhpc.compiled import njit
from swimhpc.physics import dynamic_oseen


@njit(inline="always")
def sqrt_gap(a, b):
    """sqrt(a) - sqrt(b) without cancellation (a >= b >= 0)."""
    return (a - b) / (math.sqrt(a) + math.sqrt(b))


@njit(fastmath={"reassoc", "contract"}, borrowing=True)
def _pair_sums(cp0, cp1, cq0, cq1, fr, Zj, Zi, rx, ry, rz):
    """sum_k of the interpolated exponential-fit coefficients times the accumulators of beads
    j and i (Z[., d, k]): the flows at i and at j of one pair. Reassociation lets the compiler
    vectorise the sums over k (results change at round-off only)."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    bx = 0.0
    by = 0.0
    bz = 0.0
    pa = 0.0
    pb = 0.0
    g = 1.0 - fr
    for k in range(cp0.shape[0]):
        cpk = g * cp0[k] + fr * cp1[k]
        cqk = g * cq0[k] + fr * cq1[k]
        zj0 = Zj[0, k]
        zj1 = Zj[1, k]
        zj2 = Zj[2, k]
        zi0 = Zi[0, k]
        zi1 = Zi[1, k]
        zi2 = Zi[2, k]
        ax += cpk * zj0
        ay += cpk * zj1
        az += cpk * zj2
        bx += cpk * zi0
        by += cpk * zi1
        bz += cpk * zi2
        pa += cqk * (rx * zj0 + ry * zj1 + rz * zj2)
        pb += cqk * (rx * zi0 + ry * zi1 + rz * zi2)
    return ax, ay, az, bx, by, bz, pa, pb


# --- Basset: I_i = int_0^{t-h} w'(tau) / sqrt(t - tau) dtau (+ jump) -------------------------

@njit(borrowing=True)
def _basset_exponential(n, stage, h, samples, expo, out):
    """The exponential scheme's part of I_i; False (nothing done) for the other schemes."""
    if expo is None:
        return False
    nb = out.shape[0]
    L = samples.shape[0]
    bS = expo.accumulators
    bW = expo.weights
    # bW[stage, k] = (c_k e1_k, c_k part_k), precomputed (history.stage_weights)
    # k outermost: contiguous rows of bS, the same summation order per (i, d)
    gsum = 0.0
    for k in range(bW.shape[1]):
        gsum += bW[stage, k, 1]
        c = bW[stage, k, 0]
        for i in range(nb):
            for d in range(3):
                out[i, d] += c * bS[k, i, d]
    if stage != 0:
        sn = n % L
        sm = (n - 1) % L
        for i in range(nb):
            for d in range(3):
                out[i, d] += gsum * (samples[sn, i, d] - samples[sm, i, d]) / h
    return True


@njit(borrowing=True)
def _basset_sampled(n, tau, h, stage, samples, w0, window, out):
    """Every stored interval (full), or the window and its mean tail (window)."""
    nb = out.shape[0]
    L = samples.shape[0]
    t = n * h + tau
    if stage != 0:
        wpart = 2.0 * sqrt_gap(h + tau, h) / h
        for i in range(nb):
            for d in range(3):
                out[i, d] += (samples[n % L, i, d] - samples[(n - 1) % L, i, d]) * wpart
    m0 = 0
    if window is not None:
        m0 = max(0, n - 1 - window.steps)
    for m in range(m0, n - 1):
        wgt = 2.0 * sqrt_gap((n - m) * h + tau, (n - m - 1) * h + tau) / h
        a = samples[(m + 1) % L]
        b = samples[m % L]
        for i in range(nb):
            for d in range(3):
                out[i, d] += wgt * (a[i, d] - b[i, d])
    if window is not None and m0 > 0:
        # tail [0, t_m0] by parts with the mean slip wbar of the period before t_m0
        tail = window.tail
        cnt = tail[0, 0, 0]
        sc = 1.0 / math.sqrt(t - m0 * h)
        st_ = 1.0 / math.sqrt(t)
        wc = samples[m0 % L]
        for i in range(nb):
            for d in range(3):
                wbar = tail[1, i, d] / cnt
                out[i, d] += (wc[i, d] - wbar) * sc + (wbar - w0[i, d]) * st_


@njit(borrowing=True)
def _basset_graded(n, tau, h, stage, basset, graded, window, out):
    """The graded scheme's I_i (swimhpc.beads.graded_history); False for the others."""
    if graded is None:
        return False
    count = 0.0
    if window is not None:
        count = window.tail[0, 0, 0]
        tail = window.tail[1]
    else:
        tail = out                     # not read: count = 0
    graded_history.basset_disturbance(n, tau, stage, h, basset.samples, basset.initial_slip,
                                      graded, count, tail, out)
    return True


@njit(inline="always")
def basset_integral(n, tau, h, stage, basset, window):
    """basset.integral = I_i at t = t_n + tau (RK stage ``stage``).

    On the first stage the accumulators hold S(t_{n-1}); on later stages :func:`push_basset`
    has advanced them to S(t_n), and Z = e^{-lam tau} S(t_n) + g (e^{-lam h} - e^{-lam tau})/lam
    is the same integral."""
    out = basset.integral
    out[:] = 0.0
    nb = out.shape[0]
    w0 = basset.initial_slip
    if n >= 1:
        if not _basset_graded(n, tau, h, stage, basset, basset.graded, window, out):
            if not _basset_exponential(n, stage, h, basset.samples, basset.exponential, out):
                _basset_sampled(n, tau, h, stage, basset.samples, w0, window, out)
    if basset.slip_jump:
        # w0 / sqrt(t) of an initial slip, as its mean over the step (all stages): the
        # impulse of the singular start-up force is then exact on every step
        tn = n * h
        jump = 2.0 * sqrt_gap(tn + h, tn) / h
        for i in range(nb):
            for d in range(3):
                out[i, d] += w0[i, d] * jump


@njit(borrowing=True)
def copy_into(dst, src):
    """dst[:] = src for (n, 3) arrays, element by element: numba's array assignment checks for
    overlap and may copy through a temporary, which a borrowing kernel cannot allocate."""
    for i in range(src.shape[0]):
        for d in range(3):
            dst[i, d] = src[i, d]


@njit(inline="always")
def push_basset(n, h, basset):
    """Store the slip of t_n; advance the Markovian accumulators to t_n."""
    if basset is None:
        return
    samples = basset.samples
    w = basset.slip
    L = samples.shape[0]
    s = n % L
    copy_into(samples[s], w)
    if n == 0:
        copy_into(basset.initial_slip, w)
        return
    _push_basset_exponential(n, h, samples, s, (n - 1) % L, basset.exponential)
    _push_basset_graded(n, h, samples, basset.graded)


@njit(borrowing=True)
def _push_basset_graded(n, h, samples, graded):
    if graded is None:
        return
    graded_history.push_basset(n, h, samples, graded)


@njit(borrowing=True)
def _push_basset_exponential(n, h, samples, s, sm, expo):
    if expo is None:
        return
    bS = expo.accumulators
    bW = expo.weights
    last = bW.shape[0] - 1
    for k in range(bW.shape[1]):
        e = bW[last, k, 0]
        part = bW[last, k, 1] / h
        for i in range(samples.shape[1]):
            for d in range(3):
                bS[k, i, d] = e * bS[k, i, d] + part * (samples[s, i, d] - samples[sm, i, d])


# --- dynamic Oseen: d_i^hist = -(1/rho_f) sum_j int_0^{t-h} H(r_ij, t - t') G_j(t') dt' -------

@njit(borrowing=True)
def interval_weight(rx, ry, rz, sa, sb, nu, gx, gy, gz, scale, out_i):
    """out_i += scale int_{sa}^{sb} H(r, s) ds . g."""
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    pa, qa = dynamic_oseen.integral(r, sa, nu)
    pb, qb = dynamic_oseen.integral(r, sb, nu)
    P = pb - pa
    Q = qb - qa
    proj = (rx * gx + ry * gy + rz * gz) / (r * r)
    out_i[0] += scale * (P * gx - Q * proj * rx)
    out_i[1] += scale * (P * gy - Q * proj * ry)
    out_i[2] += scale * (P * gz - Q * proj * rz)


@njit(borrowing=True)
def _oseen_exponential(n, stage, pos, scale, samples, expo, out):
    """The exponential scheme's d_i^hist; False (nothing done) for the other schemes."""
    if expo is None:
        return False
    nb = pos.shape[0]
    L = samples.shape[0]
    sn = n % L
    sm = (n - 1) % L
    oS = expo.accumulators
    oW = expo.weights
    cp = expo.cp
    cq = expo.cq
    Z = expo.stage_sums
    K = oW.shape[1]
    # Z[j, d, k] = int_0^{t-h} e^{-lam_k (t - t')} G_jd(t') dt' (k contiguous)
    for k in range(K):
        e1 = oW[stage, k, 0]
        part = 0.5 * oW[stage, k, 1]
        for j in range(nb):
            for d in range(3):
                Z[j, d, k] = e1 * oS[k, j, d] + (samples[sn, j, d] + samples[sm, j, d]) * part
    for i in range(nb):
        for j in range(i + 1, nb):          # H(r) = H(-r): one table look-up per pair
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            rz = pos[i, 2] - pos[j, 2]
            r2 = rx * rx + ry * ry + rz * rz
            x = (0.5 * math.log(r2) - expo.r_ln0) / expo.r_dln
            ix = min(max(int(x), 0), cp.shape[0] - 2)
            fr = min(max(x - ix, 0.0), 1.0)
            ax, ay, az, bx, by, bz, pa, pb = _pair_sums(
                cp[ix], cp[ix + 1], cq[ix], cq[ix + 1], fr, Z[j], Z[i], rx, ry, rz)
            pa /= r2
            pb /= r2
            out[i, 0] += scale * (ax - pa * rx)
            out[i, 1] += scale * (ay - pa * ry)
            out[i, 2] += scale * (az - pa * rz)
            out[j, 0] += scale * (bx - pb * rx)
            out[j, 1] += scale * (by - pb * ry)
            out[j, 2] += scale * (bz - pb * rz)
    return True


@njit(borrowing=True)
def _separation(pos, i, j, s1, s2, retarded, t):
    """r_i(t) - r_j at the interval [t_m, t_m+1] (s1, s2 its slots): current, or retarded with
    the mean of the stored frame positions of the interval's ends (arguments.Retarded)."""
    if retarded is None:
        return pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], pos[i, 2] - pos[j, 2]
    ph = retarded.positions
    rx = pos[i, 0] - 0.5 * (ph[s1, j, 0] + ph[s2, j, 0])
    ry = graded_history.frame_y(pos[i, 1], t, retarded.comoving) - 0.5 * (ph[s1, j, 1]
                                                                          + ph[s2, j, 1])
    rz = pos[i, 2] - 0.5 * (ph[s1, j, 2] + ph[s2, j, 2])
    return rx, ry, rz


@njit(borrowing=True)
def _oseen_sampled(n, tau, t0, h, stage, pos, oseen, window, scale, out):
    """Every stored interval (full), or the window and its mean-force tail (window)."""
    first = stage == 0
    nu = oseen.nu
    t = t0 + n * h + tau
    nb = pos.shape[0]
    samples = oseen.samples
    retarded = oseen.retarded
    L = samples.shape[0]
    m0 = 0
    if window is not None:
        m0 = max(0, n - 1 - window.steps)
        tail = window.tail
    for i in range(nb):
        for j in range(nb):
            if i == j:
                continue
            for m in range(m0, n - 1 if first else n):
                s1 = m % L
                s2 = (m + 1) % L
                if m == n - 1:
                    sa = h
                    sb = h + tau
                else:
                    sa = (n - m - 1) * h + tau
                    sb = (n - m) * h + tau
                rx, ry, rz = _separation(pos, i, j, s1, s2, retarded, t)
                interval_weight(rx, ry, rz, sa, sb, nu,
                                0.5 * (samples[s1, j, 0] + samples[s2, j, 0]),
                                0.5 * (samples[s1, j, 1] + samples[s2, j, 1]),
                                0.5 * (samples[s1, j, 2] + samples[s2, j, 2]), scale, out[i])
            if window is not None and m0 > 0:
                cnt = tail[0, 0, 0]
                rx = pos[i, 0] - pos[j, 0]
                ry = pos[i, 1] - pos[j, 1]
                rz = pos[i, 2] - pos[j, 2]
                interval_weight(rx, ry, rz, t - m0 * h, t, nu, tail[2, j, 0] / cnt,
                                tail[2, j, 1] / cnt, tail[2, j, 2] / cnt, scale, out[i])


@njit(inline="always")
def oseen_disturbance(n, tau, t0, h, stage, pos, oseen, window):
    """oseen.disturbance = d_i^hist at t = t_n + tau (RK stage ``stage``)."""
    out = oseen.disturbance
    out[:] = 0.0
    if n < 1:
        return
    scale = -1.0 / oseen.rho_f
    if _oseen_graded(n, tau, t0, h, stage, pos, oseen, oseen.graded, window, out):
        return
    if not _oseen_exponential(n, stage, pos, scale, oseen.samples, oseen.exponential, out):
        _oseen_sampled(n, tau, t0, h, stage, pos, oseen, window, scale, out)


@njit(borrowing=True)
def _oseen_graded(n, tau, t0, h, stage, pos, oseen, graded, window, out):
    """The graded scheme's d_i^hist (swimhpc.beads.graded_history); False for the others."""
    if graded is None:
        return False
    count = 0.0
    if window is not None:
        count = window.tail[0, 0, 0]
        tail = window.tail[2]
    else:
        tail = out                     # not read: count = 0
    graded_history.oseen_disturbance(n, tau, stage, h, t0, oseen.nu, oseen.rho_f, pos,
                                     oseen.samples, graded, count, tail, out)
    return True


@njit(inline="always")
def push_oseen(n, h, t0, pos, forces, oseen):
    """Store the force G (and the frame position, retarded separations) of t_n = t0 + n h;
    advance the Markovian accumulators and the graded blocks to t_n."""
    if oseen is None:
        return
    samples = oseen.samples
    L = samples.shape[0]
    s = n % L
    copy_into(samples[s], forces)
    _push_positions(s, pos, oseen.retarded, t0 + n * h)
    _push_oseen_graded(n, h, t0, pos, samples, oseen.graded)
    if n == 0:
        return
    _push_oseen_exponential(samples, s, (n - 1) % L, oseen.exponential)


@njit(borrowing=True)
def _push_positions(s, pos, retarded, t):
    if retarded is None:
        return
    graded_history.frame_positions(pos, t, retarded.comoving, retarded.positions[s])


@njit(borrowing=True)
def _push_oseen_graded(n, h, t0, pos, samples, graded):
    if graded is None:
        return
    graded_history.push_oseen(n, h, t0, pos, samples, graded)


@njit(borrowing=True)
def _push_oseen_exponential(samples, s, sm, expo):
    if expo is None:
        return
    oS = expo.accumulators
    oW = expo.weights
    last = oW.shape[0] - 1
    for k in range(oW.shape[1]):
        e = oW[last, k, 0]
        part = 0.5 * oW[last, k, 1]
        for i in range(samples.shape[1]):
            for d in range(3):
                oS[k, i, d] = e * oS[k, i, d] + part * (samples[s, i, d] + samples[sm, i, d])


# --- window scheme: the tail mean ------------------------------------------------------------

@njit(borrowing=True)
def _tail_add(row, part, m, sign):
    """row += sign * the sample of step m of an optional memory part (Basset or Oseen)."""
    if part is None:
        return
    samples = part.samples
    L = samples.shape[0]
    for i in range(row.shape[0]):
        for d in range(3):
            row[i, d] += sign * samples[m % L, i, d]


@njit(inline="always")
def advance_tail(n, window, basset, oseen):
    """Before step n: the tail mean covers samples [max(0, m0 - P), m0], m0 = n - 1 - W."""
    if window is None:
        return
    tail = window.tail
    m0 = n - 1 - window.steps
    if m0 < 1:
        return
    first = 0 if m0 == 1 else m0
    for m in range(first, m0 + 1):
        tail[0, 0, 0] += 1.0
        _tail_add(tail[1], basset, m, 1.0)
        _tail_add(tail[2], oseen, m, 1.0)
    lo = m0 - window.period_steps
    if lo >= 1:
        tail[0, 0, 0] -= 1.0
        _tail_add(tail[1], basset, lo - 1, -1.0)
        _tail_add(tail[2], oseen, lo - 1, -1.0)
