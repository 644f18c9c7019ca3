"""The graded history (issue 12) against the independent NumPy reference of the appendix-A
convolution (swimhpc.beads.history_reference), and its identities.

Synthetic histories with the scales of the tetrahedron at U/v_s = 250 (tests/physics/
retarded_cases.py). The graded sum is a second-order quadrature (interval means) of the same integral plus the block and far-zone
approximations, so it agrees with the reference to O((omega h)^2) ~ 2e-5 of the largest
component; the tolerances say what each comparison measured.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swimhpc.beads import graded_blocks as gb
from swimhpc.beads import graded_history as gh
from swimhpc.beads import graded_layout as gl
from swimhpc.beads import history_reference as ref
from swimhpc.beads import kernel_tables as kt
from swimhpc.beads.run import TABLEAUX
from swimhpc.physics import dynamic_oseen

from retarded_cases import EPS, H, NU, OMEGA, RHO_F, T, U, shaking, trajectory


def _graded(n_steps, window, *, current=False, comoving=None, far_periods=gl.FAR_PERIODS,
            run_steps=None):
    run_steps = run_steps or n_steps
    lay = gl.make_layout(H, T, window, run_steps, fine=gl.FINE, per_level=gl.PER_LEVEL,
                         cap_fraction=gl.CAP_FRACTION, far_periods=far_periods)
    buf = gl.allocate(gl.oseen_buffers(lay, 4, run_steps))
    far, err = gh.far_oseen(lay, buf, H, run_steps * H, NU, 1.5)
    assert err < 1e-6
    g = gh.graded_oseen(lay, buf, far, current=current, comoving=comoving)
    return lay, g


def _push_all(lay, g, positions, forces, n):
    samples = np.zeros((lay.samples, 4, 3))
    x = positions(np.arange(n + 1) * H)
    f = forces(np.arange(n + 1) * H)
    for m in range(n + 1):
        samples[m % lay.samples] = f[m]
        gh.push_oseen(m, H, 0.0, x[m], samples, g)
    return samples


def _graded_at(n, tau, window, positions, forces, **kw):
    """d^hist at t_n + tau from the graded sum (samples up to n pushed if tau > 0)."""
    lay, g = _graded(n + 2, window, **kw)
    after = tau > 0.0
    samples = _push_all(lay, g, positions, forces, n if after else n - 1)
    out = np.zeros((4, 3))
    gh.oseen_sum(n, tau, after, H, 0.0, NU, RHO_F, positions(n * H + tau)[0], samples, g,
                 0.0, np.zeros((4, 3)), out)
    return out, lay


def test_kernel_tables_match_the_closed_forms():
    """psi and beta (the tabulated kernel and its antiderivative) against dynamic_oseen over
    Y in (0, 8): below 1e-9 of |p| + |q| (4-point cubics on 4096 intervals)."""
    table = kt.tables()
    rng = np.random.default_rng(0)
    worst = 0.0
    for r, s in zip(rng.uniform(0.05, 2.0, 3000), 10 ** rng.uniform(-4, 1.5, 3000)):
        Y = r / math.sqrt(4 * NU * s)
        p, q = dynamic_oseen.kernel(r, s, NU)
        pp, pq = kt.psi(Y, table)
        c = (4 * NU * s) ** -1.5
        worst = max(worst, (abs(pp * c - p) + abs(pq * c - q)) / (abs(p) + abs(q)))
        P, Q = dynamic_oseen.integral(r, s, NU)
        bp, bq = kt.beta(Y, table)
        P2, Q2 = (bp + kt.ALPHA_P0) / (2 * NU * r), (bq - kt.ALPHA_P0) / (2 * NU * r)
        worst = max(worst, (abs(P2 - P) + abs(Q2 - Q)) / (abs(P) + abs(Q)))
    assert worst < 1e-9


def test_far_radial_functions_are_the_derivatives_of_the_kernel():
    """p, F = q/r^2 and their u = r^2 derivatives against dynamic_oseen and its central
    differences (step 1e-4 r: good to ~1e-7 of the derivative at r = 0.05, where p hardly
    depends on r)."""
    for r, s in ((0.05, 1.6), (0.3, 1.6), (1.0, 3.0), (2.0, 5.0), (3.0, 1.6)):
        p, pu, puu, F, Fu, Fuu = (float(v) for v in kt.far_radial(r, s, NU))
        e = 1e-4 * r
        pk, qk = dynamic_oseen.kernel(r, s, NU)
        assert p == pytest.approx(pk, rel=1e-12)
        assert F == pytest.approx(qk / r ** 2, rel=1e-12)

        def du(fn, x0, step):
            return (fn(x0 + step) - fn(x0 - step)) / (2 * step)
        pf = lambda rr: dynamic_oseen.kernel(rr, s, NU)[0]             # noqa: E731
        Ff = lambda rr: dynamic_oseen.kernel(rr, s, NU)[1] / rr ** 2  # noqa: E731
        assert pu == pytest.approx(du(pf, r, e) / (2 * r), rel=1e-6)
        assert Fu == pytest.approx(du(Ff, r, e) / (2 * r), rel=1e-6)
        pu_f = lambda rr: float(kt.far_radial(rr, s, NU)[1])            # noqa: E731
        Fu_f = lambda rr: float(kt.far_radial(rr, s, NU)[4])            # noqa: E731
        assert puu == pytest.approx(du(pu_f, r, e) / (2 * r), rel=1e-5)
        assert Fuu == pytest.approx(du(Fu_f, r, e) / (2 * r), rel=1e-5)


def test_taylor_contraction_is_third_order():
    """H(R - delta) G from the second-order contraction: the error falls by ~8 when delta
    halves (measured 4.7 and 9.0; the first-order term alone falls by 2)."""
    rng = np.random.default_rng(3)
    Rb = np.array([0.21, -0.17, 0.3])
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    G = rng.normal(size=3)
    s = 2.0
    errors = []
    for eps in (0.2, 0.1, 0.05):
        dl = eps * direction
        fns = [float(v) for v in kt.far_radial(np.linalg.norm(Rb), s, NU)]
        p, pu, puu, F, Fu, Fuu = fns
        M1raw = np.outer(dl, G)
        Sraw = np.array([[dl[c] * dl[d] * G[b] for b in range(3)] for (c, d) in gh.PAIRS])
        out = np.zeros(3)
        gh.taylor2(Rb, np.array([p * G, F * G]), np.array([pu * M1raw, Fu * M1raw, F * M1raw]),
                   np.array([f * Sraw for f in (pu, puu, F, Fu, Fuu)]), out, 1.0, np.zeros(64))
        exact = dynamic_oseen.tensor(Rb - dl, s, NU) @ G
        errors.append(np.abs(out - exact).max())
    assert errors[0] / errors[1] > 6.0 and errors[1] / errors[2] > 6.0


@pytest.mark.parametrize("separation", ["retarded", "retarded-comoving"])
@pytest.mark.parametrize("window_periods, tau", [(1.0, 0.0), (1.0, 0.5e-3), (6.0, 0.0),
                                                 (None, 1e-3)])
def test_graded_sum_matches_the_reference(separation, window_periods, tau):
    """Window 1 T (blocks only, the straddling block), 6 T (blocks, the far zone of the
    second-order Taylor expansion from 4 T and the window's subtraction), the whole history
    (far zone, no window); at t_n and at a later Runge-Kutta stage. t = 2.3 s (5.75 T).
    Measured: 1.5e-5 .. 4e-5 of the largest component (the interval quadrature's (omega h)^2);
    tolerance 1e-4."""
    positions, forces = trajectory()
    n = 2300
    window = 10 ** 7 if window_periods is None else int(round(window_periods * T / H))
    comoving = shaking() if separation == "retarded-comoving" else None
    graded, lay = _graded_at(n, tau, window, positions, forces, comoving=comoving)
    if window_periods is not None and window_periods > gl.FAR_PERIODS:
        assert lay.far > 0
    t = n * H + tau
    m0 = max(0, n - 1 - window)
    expected = ref.disturbance(t, positions(t)[0], positions, forces, nu=NU, rho_f=RHO_F,
                               s_min=H, t_start=m0 * H, separation=separation,
                               shaking=(U, OMEGA, EPS), panel=0.005)
    assert np.abs(graded - expected).max() < 1e-4 * np.abs(expected).max()


def _identity(separation, positions, forces, window):
    n = 2300
    comoving = shaking() if separation == "retarded-comoving" else None
    retarded, _ = _graded_at(n, 0.5e-3, window, positions, forces, comoving=comoving)
    current, _ = _graded_at(n, 0.5e-3, window, positions, forces, comoving=comoving,
                            current=True)
    return retarded, current


@pytest.mark.parametrize("window", [400, 10 ** 7])
def test_beads_at_rest_retarded_equals_current(window):
    """Beads held fixed: the lab-frame retarded sum is the current one to round-off (the far
    zone's expansion point is the mean of identical positions: 1e-16 relative)."""
    positions, forces = trajectory(moving=False)
    retarded, current = _identity("retarded", positions, forces, window)
    assert np.abs(retarded - current).max() <= 1e-13 * np.abs(current).max()


@pytest.mark.parametrize("window", [400, 10 ** 7])
def test_beads_moving_with_the_liquid_comoving_equals_current(window):
    """Beads carried by the liquid (x_j(t) = x_j(0) + X0(t) e_y): the co-moving retarded sum is
    the current one to round-off; the lab-frame one is not."""
    positions, forces = trajectory(moving=False, with_liquid=True)
    retarded, current = _identity("retarded-comoving", positions, forces, window)
    assert np.abs(retarded - current).max() <= 1e-12 * np.abs(current).max()
    lab, _ = _identity("retarded", positions, forces, window)
    assert np.abs(lab - current).max() > 1e-2 * np.abs(current).max()


def test_extrapolated_stages_follow_the_reference():
    """The quadratic extrapolation of the evaluations at t_(n-2), t_(n-1), t_n to the stage
    times t_n + h/2, t_n + h against the reference: as accurate as the sum itself (measured
    3e-5; the extrapolation alone is ~ (omega h)^3 / 6 = 6e-7); tolerance 1e-4."""
    positions, forces = trajectory()
    n = 1200
    lay, g = _graded(n + 2, 10 ** 7)
    samples = np.zeros((lay.samples, 4, 3))
    out = np.zeros((4, 3))
    zero = np.zeros((4, 3))
    for m in range(n + 1):
        x = positions(m * H)[0]
        gh.oseen_disturbance(m, 0.0, 0, H, 0.0, NU, RHO_F, x, samples, g, 0.0, zero, out)
        samples[m % lay.samples] = forces(m * H)[0]
        gh.push_oseen(m, H, 0.0, x, samples, g)
    for tau in (0.5 * H, H):
        t = n * H + tau
        gh.oseen_disturbance(n, tau, 1, H, 0.0, NU, RHO_F, positions(t)[0], samples, g, 0.0,
                             zero, out)
        expected = ref.disturbance(t, positions(t)[0], positions, forces, nu=NU, rho_f=RHO_F,
                                   s_min=H, separation="retarded", panel=0.005)
        assert np.abs(out - expected).max() < 1e-4 * np.abs(expected).max()


def _basset_reference(t, slip, s_min, t_start):
    """int_{t_start}^{t - s_min} w'(t') / sqrt(t - t') dt' by Gauss-Legendre (slip: callable)."""
    s, w = ref.lag_nodes(s_min, t - t_start, 0.005, 8)
    eps = 1e-6
    deriv = (slip(t - s + eps) - slip(t - s - eps)) / (2 * eps)
    return np.einsum("s,sid->id", w / np.sqrt(s), deriv)


@pytest.mark.parametrize("cover", ["basset", "oseen"])
@pytest.mark.parametrize("window", [400, 2400, 10 ** 7])
def test_graded_basset_matches_the_reference(window, cover):
    """The Basset memory int w'/sqrt(t - t') over lags >= h (blocks, far-zone exponentials),
    on the solver's Basset cover (far zone from gl.BASSET_FAR intervals) and on the dynamic
    Oseen one (blocks to 4 T): measured 7.8e-5 .. 8.3e-5 of the largest component
    (2026-12-24, the same at b729005; the "3e-6 .. 2e-5" written here before could not be
    reproduced), nearly equal for both covers and every window, so most of it is common to
    them (the newest intervals or the reference quadrature); tolerance 1e-4."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(4, 3))
    ph = rng.uniform(0, 2 * np.pi, (4, 3))

    def slip(tp):
        tp = np.atleast_1d(np.asarray(tp, dtype=float))[:, None, None]
        return a[None] * np.sin(OMEGA * tp + ph[None]) + 0.1 * a[None] * tp

    n = 2300
    tau = 0.5 * H
    if cover == "basset":
        lay = gl.basset_layout_for(H, T, window, n + 2)
        assert lay.far == gl.BASSET_FAR
    else:
        lay = gl.make_layout(H, T, window, n + 2, fine=gl.FINE, per_level=gl.PER_LEVEL,
                             cap_fraction=gl.CAP_FRACTION, far_periods=gl.FAR_PERIODS)
    buf = gl.allocate(gl.basset_buffers(lay, 4, n + 2))
    far, err = gh.far_basset(lay, buf, H, (n + 2) * H)
    g = gh.graded_basset(lay, buf, far, dt=H, stage_c=TABLEAUX["rk4"][2])
    samples = np.zeros((lay.samples, 4, 3))
    w = slip(np.arange(n + 1) * H)
    for m in range(n + 1):
        samples[m % lay.samples] = w[m]
        gh.push_basset(m, H, samples, g)
    out = np.zeros((4, 3))
    gh.basset_sum(n, tau, True, H, samples, w[0], g, 0.0, np.zeros((4, 3)), out)
    t = n * H + tau
    m0 = max(0, n - 1 - window)
    expected = _basset_reference(t, slip, H, m0 * H)
    err = np.abs(out - expected).max() / np.abs(expected).max()
    print(f"graded Basset, {cover} cover, window {window}: {err:.1e}")
    assert err < 1e-4


@pytest.mark.parametrize("window", [400, 2400, 10 ** 7])
def test_the_basset_stage_sums_are_the_sums_of_every_stage(window):
    """graded_history.basset_disturbance: the sum taken at stage 0 at every stage offset (rk4:
    0, h/2, h; before the push of step n) plus, at a later stage, the part of interval n - 1
    against basset_sum at that stage after the push, over 2 x 8 steps (two far-zone block
    entries of the Basset cover), windows 400 and 2400 steps (the edge inside the far zone)
    and the whole history. Stage 0 is the same computation (0 difference); a later stage
    differs by round-off (measured <= 4.2e-14 of the largest component; tolerance 1e-12)
    except at a step where the far zone's boundary moves: the 8 intervals entering it are
    in the stage sums' blocks (taken before the push) and in basset_sum's exponentials (after
    it), the block quadrature's error, measured 3.9e-8 .. 4.9e-8; tolerance 1e-6."""
    rng = np.random.default_rng(11)
    a = rng.normal(size=(4, 3))
    ph = rng.uniform(0, 2 * np.pi, (4, 3))
    n_end = 2320
    lay = gl.basset_layout_for(H, T, window, n_end + 2)
    buf = gl.allocate(gl.basset_buffers(lay, 4, n_end + 2))
    far, _ = gh.far_basset(lay, buf, H, (n_end + 2) * H)
    g = gh.graded_basset(lay, buf, far, dt=H, stage_c=TABLEAUX["rk4"][2])
    samples = np.zeros((lay.samples, 4, 3))
    times = np.arange(n_end + 1) * H
    w = a[None] * np.sin(OMEGA * times[:, None, None] + ph[None]) + 0.1 * a[None] * times[:, None, None]
    tail_count, tail_slip = 0.0, np.zeros((4, 3))
    worst = {True: 0.0, False: 0.0}                     # crossing step or not
    for m in range(n_end + 1):
        crossing = gb.far_boundary(m + 1, lay) > gb.far_boundary(m, lay)
        if m >= n_end - 16:
            got = np.zeros((4, 4, 3))
            gh.basset_disturbance(m, 0.0, 0, H, samples, w[0], g, tail_count, tail_slip, got[0])
        samples[m % lay.samples] = w[m]
        if m >= n_end - 16:
            want = np.zeros((4, 3))
            gh.basset_sum(m, 0.0, False, H, samples, w[0], g, tail_count, tail_slip, want)
            scale = np.abs(want).max()
            assert np.array_equal(got[0], want)
        gh.push_basset(m, H, samples, g)
        if m >= n_end - 16:
            for stage, c in enumerate((0.5, 0.5, 1.0), start=1):
                gh.basset_disturbance(m, c * H, stage, H, samples, w[0], g, tail_count,
                                      tail_slip, got[stage])
                gh.basset_sum(m, c * H, True, H, samples, w[0], g, tail_count, tail_slip,
                              want)
                worst[crossing] = max(worst[crossing], np.abs(got[stage] - want).max() / scale)
    print(f"window {window}: stage sums vs every stage, max {worst[False]:.1e} "
          f"({worst[True]:.1e} where the far zone takes a block in)")
    assert worst[False] < 1e-12
    assert 0.0 < worst[True] < 1e-6


@pytest.mark.parametrize("dt, t_end", [(2.5e-4, 24.0), (1e-3, 16.0), (1e-5, 24.0),
                                       (1e-5, 240.0)])
def test_the_basset_far_fit_keeps_its_accuracy_for_long_runs(dt, t_end):
    """The Basset far zone's exponentials on [64 h, t_end] (graded_layout.basset_far_terms,
    7.5 per decade, 24 to 48): the fit's max relative error stays below 1e-7 from the
    paper's protocol (3.2 decades, 24 terms: 3.4e-8) to dt = 1e-5 over 600 periods
    (5.6 decades, 42 terms: 4.6e-10); with a fixed 24 terms the last two cases fit to
    5.6e-6 and 5.8e-5 (the test then fails)."""
    from swimhpc.beads import history

    run_steps = int(round(t_end / dt))
    lay = gl.basset_layout_for(dt, T, run_steps + 1, run_steps)
    terms = gl.basset_far_terms(lay, run_steps)
    assert gl.BASSET_FAR_TERMS <= terms <= 48
    _, _, err = history.far_basset_exponentials(lay.far * dt, t_end, terms)
    print(f"dt {dt}, t_end {t_end}: {terms} terms, fit {err:.1e}")
    assert err < 1e-7
