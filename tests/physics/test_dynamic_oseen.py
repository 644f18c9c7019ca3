"""The dynamic Oseen tensor of appendix A: limits, antiderivative and the float64 series."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from swimhpc.physics import dynamic_oseen as do
from swimhpc.physics.oseen_tensor import oseen

NU = 100.0 / 240.0
RHO_F = 240.0
ETA = 100.0


@pytest.mark.parametrize("r", [0.2, 0.25, 0.5, 2.0])
def test_time_integral_is_the_steady_oseen_tensor(r):
    rvec = r * np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    integral = do.integrated_tensor(rvec, math.inf, NU) / RHO_F
    a, c = oseen(r, ETA)
    rh = rvec / r
    np.testing.assert_allclose(integral, a * np.eye(3) + c * np.outer(rh, rh), rtol=1e-14)
    # the antiderivative approaches it from below with the t^{-1/2} tail: 1 - O(r/sqrt(nu s))
    far = do.integrated_tensor(rvec, 1e8, NU) / RHO_F
    np.testing.assert_allclose(far, integral, rtol=1e-4 * r / 0.2)


@pytest.mark.parametrize("r", [0.2, 1.0])
def test_short_time_limit_is_the_potential_dipole(r):
    rvec = np.array([0.0, r, 0.0])
    rh = rvec / r
    dipole = (3.0 * np.outer(rh, rh) - np.eye(3)) / (4.0 * math.pi * r ** 3)
    for s in (1e-6 * r * r / NU, 1e-3 * r * r / NU):
        np.testing.assert_allclose(do.tensor(rvec, s, NU), dipole, rtol=1e-12, atol=0)
    np.testing.assert_allclose(do.tensor(rvec, 0.0, NU), dipole, rtol=1e-15)


@pytest.mark.parametrize("r", [0.2, 0.25, 2.0])
@pytest.mark.parametrize("s", [1e-4, 1e-2, 0.1, 1.0, 10.0])
def test_antiderivative_matches_quadrature(r, s):
    knot = r * r / NU
    for k in (0, 1):
        num = quad(lambda t: do.kernel(r, t, NU)[k], 0.0, s, points=[min(knot, s / 2)],
                   limit=400, epsabs=0, epsrel=1e-12)[0]
        assert do.integral(r, s, NU)[k] == pytest.approx(num, rel=1e-10, abs=1e-14)


def test_series_and_closed_form_agree_at_the_switch():
    r = 0.25
    s_switch = r * r / (4.0 * NU * do.SERIES_Y ** 2)
    for f in (do.kernel, do.integral):
        lo = np.array(f(r, s_switch * (1 + 1e-9), NU))   # series side (Y < 1)
        hi = np.array(f(r, s_switch * (1 - 1e-9), NU))   # closed form
        np.testing.assert_allclose(lo, hi, rtol=1e-7)


def test_long_time_tail_is_isotropic_t_minus_three_halves():
    r, s = 0.25, 1e6
    p, q = do.kernel(r, s, NU)
    assert p == pytest.approx(1.0 / (12.0 * (math.pi * NU * s) ** 1.5), rel=1e-5)
    assert abs(q) < 1e-6 * p
    # the series keeps full precision where the closed form cancels (nu s >> r^2)
    p2, _ = do.kernel(r, 4 * s, NU)
    assert p / p2 == pytest.approx(8.0, rel=1e-5)


def test_window_of_one_period_misses_much_of_the_mean_interaction():
    """The note's warning: a window of one period (0.4) keeps only part of the integral."""
    r = 0.25
    P_window, _ = do.integral(r, 0.4, NU)
    P_inf, _ = do.integral(r, math.inf, NU)
    assert 0.3 < 1 - P_window / P_inf < 0.6


def test_far_branch_is_the_dipole_integral():
    r = 0.25
    for f in (1 - 1e-9, 1 + 1e-9):
        s = r * r / (4.0 * NU * (do.FAR_Y * f) ** 2)
        P, Q = do.integral(r, s, NU)
        assert P == pytest.approx(-s / (4 * math.pi * r ** 3), rel=1e-15)
        assert Q == pytest.approx(-3 * s / (4 * math.pi * r ** 3), rel=1e-15)
