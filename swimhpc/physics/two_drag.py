"""The analytic two-drag model of section 3 of the paper.

A stiff particle of mass M and displaced fluid mass M_f obeys eq. (max_riley_approx),

    M dv/dt = zeta(t) [u0(t) - v] + M_f du0/dt  (- (M - M_f) g with gravity),

with zeta = zeta1 on 0 < t < T/2 (where u0 = U sin wt > 0) and zeta2 on T/2 < t < T
(eq. zeta_t). With added mass, M -> M + M_f/2 and M_f -> 3 M_f/2 (M - M_f is unchanged);
the caller makes that substitution.

* :func:`amplitude_phase`: A and phi for a constant drag, eqs. (def_A), (def_phi).
* :func:`mean_velocity`: the closed form v_n, eqs. (gamma) and (vm_ana), in the
  overflow-safe form: with E_j = exp(-zeta_j pi/(w M)) the factor
  (e^{a2} - e^{a1})/(e^{a1+a2} - 1) equals (E1 - E2)/(1 - E1 E2), evaluated with expm1.
* :func:`gravity_velocity`: the gravity contribution v_s of section 3 (quasi-static).
* :func:`integrate_periodic`: a direct integration of the piecewise-constant ODE (any eps,
  with gravity), used to check the closed form and to run eps != 0. Its compiled loop is
  :func:`swimhpc.physics.two_drag_kernel.half_period`, imported when the integration runs,
  so this module (and the closed form the scene layer uses for v_s) loads without numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


def amplitude_phase(zeta, M, M_f, omega, U=1.0):
    """A and phi of v = A sin(wt + phi) for a constant drag zeta (eqs. def_A, def_phi)."""
    zeta, M, M_f, omega = map(np.asarray, (zeta, M, M_f, omega))
    A = U * np.sqrt((zeta**2 + omega**2 * M_f**2) / (zeta**2 + omega**2 * M**2))
    phi = -np.arctan(zeta * omega * (M - M_f) / (M * M_f * omega**2 + zeta**2))
    return A, phi


def gamma(zeta1, zeta2, M, M_f, omega):
    """Gamma of eq. (gamma): its sign is the sign of v_n (appendix C)."""
    w2M2 = omega**2 * M**2
    return (zeta1 - zeta2) * (M - M_f) / ((w2M2 + zeta2**2) * (w2M2 + zeta1**2))


def mean_velocity(zeta1, zeta2, M, M_f, U, omega):
    """Mean velocity v_n of the two-drag model, eq. (vm_ana), overflow-safe.

    zeta1 acts on 0 < t < T/2, zeta2 on T/2 < t < T; u0 = U sin(wt). Works elementwise on
    numpy arrays; plain numbers take the same formula with :mod:`math` (a campaign task of
    this model is a few microseconds of physics, and numpy's overhead on 0-d arrays would
    be most of it). Exact for the piecewise-constant model (no gravity, eps = 0).
    """
    args = (zeta1, zeta2, M, M_f, U, omega)
    if all(type(x) in (float, int) for x in args):
        return _mean_velocity(math, *(float(x) for x in args))
    out = _mean_velocity(np, *np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                    for x in args)))
    return out[()] if out.ndim == 0 else out


def _mean_velocity(xp, zeta1, zeta2, M, M_f, U, omega):
    """Eq. (vm_ana) with the functions of ``xp`` (:mod:`math` or :mod:`numpy`)."""
    a1 = zeta1 * math.pi / (omega * M)
    a2 = zeta2 * math.pi / (omega * M)
    # (e^{a2} - e^{a1}) / (e^{a1+a2} - 1) = (E1 - E2) / (1 - E1 E2), E_j = e^{-a_j}
    factor = (xp.expm1(-a1) - xp.expm1(-a2)) / (-xp.expm1(-(a1 + a2)))
    w2M2 = omega**2 * M**2
    bracket = ((zeta1 + zeta2) * (zeta1 * zeta2 + w2M2)
               + (zeta1 - zeta2) * (w2M2 - zeta1 * zeta2) * factor)
    return gamma(zeta1, zeta2, M, M_f, omega) * U * omega**2 * M / (2 * zeta1 * zeta2
                                                                      * math.pi) * bracket


def gravity_velocity(zeta1, zeta2, M, M_f, g):
    """The gravity contribution v_s = (g/2) [(M_f - M)/zeta1 + (M_f - M)/zeta2] (section 3)."""
    return 0.5 * g * ((M_f - M) / zeta1 + (M_f - M) / zeta2)


# --------------------------------------------------------------------------------------
# direct integration of the piecewise-constant ODE
# --------------------------------------------------------------------------------------

@lru_cache(maxsize=None)
def gauss_legendre(stages: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Butcher tableau (c, A, b) of the s-stage Gauss-Legendre method (order 2s, A-stable)."""
    x, _ = np.polynomial.legendre.leggauss(stages)
    c = (x + 1.0) / 2.0
    A = np.empty((stages, stages))
    b = np.empty(stages)
    for j in range(stages):
        others = np.delete(c, j)
        lj = (np.polynomial.Polynomial.fromroots(others) / np.prod(c[j] - others)
              if stages > 1 else np.polynomial.Polynomial([1.0]))
        integral = lj.integ()
        b[j] = integral(1.0) - integral(0.0)
        A[:, j] = integral(c) - integral(0.0)
    return c, A, b


@dataclass(frozen=True)
class PeriodicSolution:
    """The periodic state of the piecewise-constant model, from :func:`integrate_periodic`."""

    v_n: float            # mean velocity over a period
    w0: float             # slip v - u0 at t = 0 on the periodic orbit
    steps: tuple[int, int]
    t: np.ndarray         # sample times over one period (if asked for)
    v: np.ndarray         # particle velocity at those times
    y: np.ndarray         # displacement of the particle since t = 0


def integrate_periodic(zeta1, zeta2, M, M_f, U, omega, eps=0.0, gravity_force=0.0,
                       steps_per_half=2000, samples_per_period=0, stages=4):
    """Integrate the piecewise-constant model over one period on its periodic orbit.

    ``gravity_force`` is (M - M_f) g with the true masses (it is not changed by added mass).
    The slip w = v - u0 obeys M w' = -zeta w + (M_f - M) du0/dt - gravity_force; it is
    integrated with an s-stage Gauss-Legendre method (order 2s), with at least
    ``steps_per_half`` steps per half period and zeta h / M <= 1/2 so that stiff cases
    (zeta pi/(w M) >> 700) stay accurate. The periodic orbit follows from linearity: one
    pass from w0 = 0 and one unforced pass from w0 = 1. Mean of u0 over a period is zero,
    so v_n = (1/T) int_0^T w dt.
    """
    from swimhpc.physics import shaking
    from swimhpc.physics.two_drag_kernel import Forcing, Interval, Samples, half_period

    c, A, b = gauss_legendre(stages)
    T = 2.0 * np.pi / omega
    half = 0.5 * T
    cf = (M_f - M) / M
    gforce = gravity_force / M
    ns = []
    intervals = []
    for j, zeta in enumerate((zeta1, zeta2)):
        lam = zeta / M
        n = int(max(steps_per_half, math.ceil(2.0 * lam * half)))
        if samples_per_period:
            per_half = max(1, samples_per_period // 2)
            n = int(math.ceil(n / per_half) * per_half)
        h = half / n
        Minv = np.linalg.inv(np.eye(stages) + h * lam * A)
        intervals.append(Interval(float(j * half), float(h), n, float(lam),
                                  Minv @ np.ones(stages), b @ Minv @ A))
        ns.append(n)
    nsamp = 2 * max(1, samples_per_period // 2) if samples_per_period else 0
    out_w = np.zeros(max(nsamp, 1))
    out_y = np.zeros(max(nsamp, 1))
    forcing = Forcing(float(cf), float(gforce), float(U), float(omega), float(eps))
    free = Forcing(0.0, 0.0, float(U), float(omega), float(eps))

    def run(w0, forced):
        w, y, k = float(w0), 0.0, 0
        for iv in intervals:
            every = iv.n // (nsamp // 2) if nsamp else 0
            w, y, k = half_period(w, y, k, iv, forcing if forced else free, c, b,
                                  Samples(every, out_w, out_y))
        return w, y

    w_forced, y_forced = run(0.0, True)
    w_free, y_free = run(1.0, False)          # P = w_free, Y = y_free
    w0 = w_forced / (1.0 - w_free)
    v_n = (y_forced + w0 * y_free) / T
    t = np.zeros(0)
    v = y = np.zeros(0)
    if nsamp:
        run(w0, True)                          # samples on the periodic orbit
        t = np.arange(1, nsamp + 1) * (T / nsamp)
        t = np.concatenate([[0.0], t])
        w_s = np.concatenate([[w0], out_w[:nsamp]])
        y_s = np.concatenate([[0.0], out_y[:nsamp]])
        v = w_s + U * (np.sin(omega * t) + eps * np.cos(2 * omega * t))
        y = y_s + shaking.displacement(t, U, omega, eps)
    return PeriodicSolution(float(v_n), float(w0), tuple(ns), t, v, y)
