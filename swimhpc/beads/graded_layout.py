"""The shape of the graded history (issue 12, ``numerics.history = "graded"``): the layout of
the cover, the sizes of its buffers and the scheme's defaults. Pure Python (no numba): the
solver declaration (:mod:`swimhpc.beads.declare`) sizes the buffers from it; the compiled
sums are in :mod:`swimhpc.beads.graded_blocks` and :mod:`swimhpc.beads.graded_history`.
"""

from __future__ import annotations

import math

import numpy as np

from swimhpc.beads.arguments import Layout

#: accumulated moments per bead and exponential of the far zone: G, xi G, xi xi G (symmetric)
MOMENTS = 30
#: rows of the dynamic Oseen node array: 8 of the nodes, 15 of work (graded_history.W_*)
NODE_ROWS = 23


def make_layout(dt: float, period: float, window_steps: int, run_steps: int, *, fine: int,
                per_level: int, cap_fraction: float, far_periods: float) -> Layout:
    """Blocks up to ``cap_fraction`` T long; the far zone from ``far_periods`` T if the window
    reaches two cap blocks beyond it (else the blocks cover the whole window)."""
    cap = max(1, int(math.floor(math.log2(max(2.0, cap_fraction * period / dt)))))
    far = int(math.ceil(far_periods * period / dt)) if far_periods > 0 else 0
    return layout_in_steps(max(1, int(round(period / dt))), window_steps, run_steps,
                           fine=fine, per_level=per_level, cap_level=cap, far=far)


def layout_in_steps(period_steps: int, window_steps: int, run_steps: int, *, fine: int,
                    per_level: int, cap_level: int, far: int) -> Layout:
    """:func:`make_layout` with the longest block (2^cap_level intervals) and the start of
    the far zone (``far`` intervals; 0: none) counted in steps."""
    size = 1 << cap_level
    if far and min(window_steps, run_steps) < far + 2 * size:
        far = 0
    windowed = window_steps < run_steps
    span = (min(window_steps + period_steps, run_steps) if far == 0 else far) + 2 * size
    ring = fine // 2 + 2 * per_level + 8
    cap_ring = span // size + 2 * per_level + 8
    need = fine + 8
    if far:
        need = max(need, far + 2 * size + 8, period_steps + 4)
    if windowed:
        need = max(need, window_steps + period_steps + size + 8)
    return Layout(fine=int(fine), per_level=int(per_level), cap_level=int(cap_level),
                  window=int(min(window_steps, run_steps + 1)), period=int(period_steps),
                  far=int(far), ring=ring, cap_ring=int(cap_ring),
                  samples=int(min(need, run_steps + 2)))


def ring_rows(lay: Layout) -> int:
    return max(lay.ring, lay.cap_ring)


def max_pieces(lay: Layout, run_steps: int) -> int:
    """An upper bound of the pieces of a cover."""
    size = 1 << lay.cap_level
    reach = min(lay.window, run_steps) if lay.far == 0 else lay.far + 2 * size
    return 2 + (lay.per_level + 1) * lay.cap_level + reach // size + 2


#: defaults of the graded scheme (docs/beads.md, "History schemes")
FINE = 8
PER_LEVEL = 4
CAP_FRACTION = 0.125
FAR_PERIODS = 4.0
FAR_TERMS = 14
#: the dynamic Oseen sum without a tail model is evaluated about every EVAL_FRACTION T (every
#: step at dt >= T/400) and extrapolated in between (swimhpc.beads.run.graded_every_stage)
EVAL_FRACTION = 1.0 / 400.0
#: the Basset memory's own cover: its kernel s^(-1/2) has no length scale to resolve (no
#: separation), so its far zone -- exponentials, exact in the slip -- starts at BASSET_FAR
#: intervals, after the fine zone and blocks of 2, 4 and 8 (cap level 3). The exponentials
#: fit s^(-1/2) on [64 h, t_end]: BASSET_TERMS_PER_DECADE per decade of t_end / (64 h), at
#: least BASSET_FAR_TERMS, at most 48 (:func:`basset_far_terms`): 24 fit to 3.4e-8 at
#: dt = 2.5e-4 and 60 periods of 0.4 (3.2 decades), 35 to 1.1e-9 over 4.6 decades, 42 to
#: 4.6e-10 over 5.6 (the fit error is in the protocol as graded_basset_fit)
BASSET_CAP_LEVEL = 3
BASSET_FAR = 64
BASSET_FAR_TERMS = 24
BASSET_TERMS_PER_DECADE = 7.5


#: the far zone's Taylor expansion in delta = xi_j(t') - c_j is used only from lags s where the
#: displacement amplitude A of the frame positions is at most FAR_EXPANSION sqrt(4 nu s):
#: in the lab frame (`retarded`) A is that of the liquid, U T (1 + |eps|/2) / (2 pi), so the
#: far zone starts at max(FAR_PERIODS T, (A / FAR_EXPANSION)^2 / (4 nu)) (:func:`far_periods`).
#: Measured (benchmarks/beads_graded.py far-zone, ▲ rho/rho_f = 15, 40 periods, against no
#: far zone): from 4 T the lab-frame v_n was off by 7.6e-4 v_s at U/v_s = 250 (A/sqrt(4 nu s)
#: = 0.29), by 1.1 v_s at 500 (0.58) and by 94 v_s of 60 at 1000, T/tau_k = 10 (1.2)
FAR_EXPANSION = 0.25


def far_periods(period: float, amplitude: float, nu: float) -> float:
    """Where the far zone starts, in periods: FAR_PERIODS, or later where the displacement
    ``amplitude`` of the frame positions needs it (FAR_EXPANSION)."""
    s = (amplitude / FAR_EXPANSION) ** 2 / (4.0 * nu)
    return max(FAR_PERIODS, s / period)


#: a window shorter than the run has a far zone only if the window reaches FAR_WINDOW_BLOCKS
#: cap blocks beyond its start (else blocks cover the whole window). The far zone of a window
#: costs a fixed ~6 us per step (its evaluation, the decay of its sums, the cap blocks that
#: enter and the interval that leaves the window) and saves ~0.04 us per cap block it
#: replaces, so it pays from about 130 cap blocks (~10 T) beyond its start. Measured
#: (benchmarks/beads_graded.py far-cost, ▲ U/v_s = 250, dt = 2.5e-4, cap blocks of 0.08 T, the
#: far zone from 5.5 T lab, 4 T co-moving; 2026-12-24, the Basset sum then extrapolated),
#: us per step with / without it: 8 T
#: window 34.4 / 26.9 (lab), 32.6 / 26.8 (co-moving); 12 T 33.1 / 29.9; 16 T (131 cap blocks
#: beyond) 33.0 / 32.5. The whole history keeps the far zone from two cap blocks on: nothing
#: leaves it, and a run of 40 periods spends most of its steps far beyond the break-even (at
#: 9-11 T of a 12-period run it still costs 25.7 against 21.9)
FAR_WINDOW_BLOCKS = 128


def layout_for(dt: float, period: float, window_steps: int, run_steps: int,
               far: float = FAR_PERIODS) -> Layout:
    """The dynamic Oseen cover; ``far``: where its far zone starts, in periods
    (:func:`far_periods`); none for a window shorter than the run that does not reach
    FAR_WINDOW_BLOCKS cap blocks beyond it."""
    lay = make_layout(dt, period, window_steps, run_steps, fine=FINE, per_level=PER_LEVEL,
                      cap_fraction=CAP_FRACTION, far_periods=far)
    if lay.far and window_steps < run_steps and (
            window_steps < lay.far + FAR_WINDOW_BLOCKS * (1 << lay.cap_level)):
        lay = make_layout(dt, period, window_steps, run_steps, fine=FINE,
                          per_level=PER_LEVEL, cap_fraction=CAP_FRACTION, far_periods=0.0)
    return lay


def basset_layout_for(dt: float, period: float, window_steps: int, run_steps: int) -> Layout:
    return layout_in_steps(max(1, int(round(period / dt))), window_steps, run_steps,
                           fine=FINE, per_level=PER_LEVEL, cap_level=BASSET_CAP_LEVEL,
                           far=BASSET_FAR)


def basset_far_terms(lay: Layout, run_steps: int) -> int:
    """Exponentials of the Basset far zone for lags [lay.far h, run_steps h]."""
    if lay.far == 0:
        return BASSET_FAR_TERMS
    decades = math.log10(max(run_steps, 2 * lay.far) / lay.far)
    return int(min(48, max(BASSET_FAR_TERMS, math.ceil(BASSET_TERMS_PER_DECADE * decades))))


def evaluation_every(dt: float, period: float) -> int:
    """Steps between evaluations of the dynamic Oseen sum: about EVAL_FRACTION T apart."""
    return max(1, int(round(EVAL_FRACTION * period / dt)))


def oseen_buffers(lay: Layout, n_beads: int, run_steps: int, terms: int = FAR_TERMS):
    """(name, shape, dtype, scratch) of the arrays of the graded dynamic Oseen history, beyond
    the force samples ``oseen_history`` (lay.samples, n, 3): the state (frame positions,
    blocks, the last evaluations, the far zone's accumulators and centre) and the scratch."""
    pieces = max_pieces(lay, run_steps)
    n = n_beads
    out = [("oseen_frame", (lay.samples, n, 3), "float64", False),
           ("oseen_blocks", (lay.cap_level + 1, ring_rows(lay), n, 4, 3), "float64", False),
           ("oseen_past", (3, n, 3), "float64", False),
           ("oseen_past_t", (3,), "float64", False),
           ("oseen_pieces", (pieces, 4), "int64", True),
           ("oseen_nodes", (NODE_ROWS, 2 * (lay.fine + pieces) + 4), "float64", True),
           ("oseen_here", (n, 3), "float64", True),
           ("oseen_scratch", (16,), "float64", True)]
    if lay.far:
        K = terms
        out += [("oseen_far_sums", (K, n, MOMENTS), "float64", False),
                ("oseen_far_centre", (n, 3), "float64", False),
                ("oseen_far_moments", (n, MOMENTS, K), "float64", True),
                ("oseen_far_centres", (n, 3), "float64", True),
                ("oseen_far_work", (64 + K,), "float64", True),
                ("oseen_far_cf", (6, K), "float64", True),
                ("oseen_far_m0", (2, 3), "float64", True),
                ("oseen_far_m1", (3, 3, 3), "float64", True),
                ("oseen_far_s2", (5, 6, 3), "float64", True)]
    return out


#: the most distinct stage offsets of an integrator (rk4: 0, h/2, h)
MAX_OFFSETS = 4


def basset_buffers(lay: Layout, n_beads: int, run_steps: int):
    """As :func:`oseen_buffers` for the Basset memory (slip samples: ``basset_history``); the
    far zone's exponentials: :func:`basset_far_terms`."""
    pieces = max_pieces(lay, run_steps)
    terms = basset_far_terms(lay, run_steps)
    out = [("basset_blocks", (lay.cap_level + 1, ring_rows(lay), n_beads, 2, 3), "float64",
            False),
           ("basset_stage_sums", (MAX_OFFSETS, n_beads, 3), "float64", True),
           ("basset_pieces", (pieces, 4), "int64", True),
           ("basset_nodes", (3 + MAX_OFFSETS, 2 * pieces), "float64", True),
           ("basset_index", (2 * pieces, 2), "int64", True),
           ("basset_one_offset", (1,), "float64", True)]
    if lay.far:
        out += [("basset_far_sums", (terms, n_beads, 3), "float64", False),
                ("basset_far_factors", (2, terms + 1), "float64", True)]
    return out


def allocate(specs) -> dict:
    """Zero arrays for (name, shape, dtype, scratch) specs (tests; the solver allocates the
    declared buffers)."""
    return {name: np.zeros(shape, dtype=dtype) for name, shape, dtype, _ in specs}


