"""Coarsened samples of the past for the graded history (issue 12, :mod:`graded_history`).

Interval m is [t_m, t_{m+1}] (t_m = m h). A signal sampled at the steps (the force G_j, the
frame position xi_j, the slip w_j) is kept three ways:

* **raw samples** of the newest steps, in a ring (slot m % L): the fine zone, the block being
  filled, and -- with a finite window -- the window and the period before it (the straddling
  block and the window scheme's tail mean), and the far-zone boundary;
* **blocks**: block a of level l covers the intervals [a 2^l, (a + 1) 2^l) and stores, per
  bead and per signal, the mean and the slope moment 12/D^3 int (t - t_c) f dt (D = 2^l h its
  duration, t_c its centre) of the piecewise-linear signal (piecewise-constant for the slip
  derivative w'). Level 1 is made from three samples, level l from two level-(l-1) blocks
  (moments add exactly: mean = (m_L + m_R)/2, slope = (s_L + s_R)/8 + 3 (m_R - m_L)/(2 D)).
  Levels up to ``cap_level``; a ring per level;
* the **cover** of the intervals [lo, n - 1) at step n, newest first: the ``fine`` newest
  intervals one by one, then ``per_level`` (or one more) blocks of each level 1, 2, ..., the
  cap-level blocks to the end. Every block is aligned to its size, so a block once complete is
  used unchanged until it leaves the cover; the boundaries between levels move by whole
  blocks.

A block is integrated by the 2-point Gauss-Legendre rule on the linear reconstruction
f(t_c +- D/(2 sqrt 3)) = mean +- slope D/(2 sqrt 3): exact at the nodes for a quadratic signal,
so the rule has the error of 2-point Gauss, ~ (omega D)^4 / 4320 for a signal of frequency
omega (module docstring of :mod:`graded_history`).
"""

from __future__ import annotations

import math

from swimhpc.compiled import njit

GAUSS = 0.5 / math.sqrt(3.0)          # node offset / D of the 2-point rule

#: channels of an Oseen block: force mean, force slope, position mean, position slope
G_MEAN, G_SLOPE, X_MEAN, X_SLOPE = range(4)
#: channels of a Basset block: slip-derivative mean and slope
W_MEAN, W_SLOPE = range(2)


@njit(inline="always")
def ring_of(lay, level):
    return lay.cap_ring if level == lay.cap_level else lay.ring


@njit(borrowing=True)
def combine(blocks, level, a, lay, child_duration):
    """blocks[level] block a from the children 2a, 2a + 1 of level - 1 (channel pairs
    (mean, slope))."""
    L = blocks[level - 1, (2 * a) % ring_of(lay, level - 1)]
    R = blocks[level - 1, (2 * a + 1) % ring_of(lay, level - 1)]
    out = blocks[level, a % ring_of(lay, level)]
    D = 2.0 * child_duration
    for i in range(out.shape[0]):
        for c in range(0, out.shape[1], 2):
            for d in range(3):
                out[i, c, d] = 0.5 * (L[i, c, d] + R[i, c, d])
                out[i, c + 1, d] = (0.125 * (L[i, c + 1, d] + R[i, c + 1, d])
                                    + 1.5 * (R[i, c, d] - L[i, c, d]) / D)


@njit(borrowing=True)
def complete_levels(n, h, blocks, lay):
    """After level 1 of the block ending at step n: the higher levels that end there."""
    level = 2
    while level <= lay.cap_level and n % (1 << level) == 0:
        combine(blocks, level, n // (1 << level) - 1, lay, (1 << (level - 1)) * h)
        level += 1


@njit(borrowing=True)
def push_linear(n, h, samples, first_channel, blocks, lay):
    """Level-1 block ending at step n (even) of the piecewise-linear signal in ``samples``
    into channels (first_channel, first_channel + 1): mean (f0 + 2 f1 + f2)/4, slope
    (f2 - f0)/(2h) over [t_{n-2}, t_n]."""
    out = blocks[1, (n // 2 - 1) % ring_of(lay, 1)]
    L = samples.shape[0]
    s0 = (n - 2) % L
    s1 = (n - 1) % L
    s2 = n % L
    for i in range(out.shape[0]):
        for d in range(3):
            f0 = samples[s0, i, d]
            f1 = samples[s1, i, d]
            f2 = samples[s2, i, d]
            out[i, first_channel, d] = 0.25 * (f0 + 2.0 * f1 + f2)
            out[i, first_channel + 1, d] = 0.5 * (f2 - f0) / h


@njit(borrowing=True)
def push_derivative(n, h, samples, blocks, lay):
    """Level-1 block ending at step n (even) of the slip derivative w' (piecewise constant,
    a = (w1 - w0)/h then b = (w2 - w1)/h): mean (a + b)/2, slope 3 (b - a)/(4h)."""
    out = blocks[1, (n // 2 - 1) % ring_of(lay, 1)]
    L = samples.shape[0]
    s0 = (n - 2) % L
    s1 = (n - 1) % L
    s2 = n % L
    for i in range(out.shape[0]):
        for d in range(3):
            a = (samples[s1, i, d] - samples[s0, i, d]) / h
            b = (samples[s2, i, d] - samples[s1, i, d]) / h
            out[i, W_MEAN, d] = 0.5 * (a + b)
            out[i, W_SLOPE, d] = 0.75 * (b - a) / h


@njit(borrowing=True)
def cover(n, lo, lay, out):
    """out[k] = (level, first interval, end, ring slot) of the pieces covering the intervals
    [lo, n - 1), newest first; level 0 is the fine zone as one piece (slot 0: unused). A
    piece whose first interval is below lo is the straddling block: only its part [lo, end)
    is in the cover. The slots of one level's consecutive blocks count down (one integer
    division per level, not per piece). Returns the number of pieces."""
    e = n - 1
    if e <= lo:
        return 0
    c = max(lo, ((e - lay.fine) >> 1) << 1)
    k = 0
    out[k, 0] = 0
    out[k, 1] = c
    out[k, 2] = e
    out[k, 3] = 0
    k += 1
    level = 1
    while c > lo:
        size = 1 << level
        if level < lay.cap_level:
            stop = ((c - lay.per_level * size) // (2 * size)) * (2 * size)
        else:
            stop = lo - size
        ring = ring_of(lay, level)
        slot = ((c - size) >> level) % ring
        while c > lo and c > stop:
            if k >= out.shape[0]:
                raise IndexError("graded history: more cover pieces than allocated")
            out[k, 0] = level
            out[k, 1] = c - size
            out[k, 2] = c
            out[k, 3] = slot
            slot = slot - 1 if slot > 0 else ring - 1
            k += 1
            c -= size
        level += 1
    return k


@njit(borrowing=True)
def far_boundary(n, lay):
    """The far zone is the intervals m < far_boundary(n) at step n (aligned to the cap block;
    lags >= lay.far h); 0 without a far zone."""
    if lay.far == 0:
        return 0
    size = 1 << lay.cap_level
    b = ((n - 1 - lay.far) // size) * size
    return max(b, 0)
