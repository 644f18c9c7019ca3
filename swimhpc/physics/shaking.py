"""The shaking of the liquid, eq. (flow) of the paper.

u0(t) = U [sin(wt) + eps cos(2wt)],  du0/dt = U w [cos(wt) - 2 eps sin(2wt)],
and the displacement of the liquid, int_0^t u0 = U [(1 - cos wt)/w + eps sin(2wt)/(2w)].
The mean of u0 over a period is zero for every eps.
"""

from __future__ import annotations

import math

import numpy as np

from swimhpc.compiled import njit


@njit(inline="always")
def velocity(t: float, amplitude: float, omega: float, eps: float) -> float:
    return amplitude * (math.sin(omega * t) + eps * math.cos(2.0 * omega * t))


@njit(inline="always")
def acceleration(t: float, amplitude: float, omega: float, eps: float) -> float:
    return amplitude * omega * (math.cos(omega * t) - 2.0 * eps * math.sin(2.0 * omega * t))


@njit(inline="always")
def displacement_at(t: float, amplitude: float, omega: float, eps: float) -> float:
    """int_0^t u0(t') dt' (eq. flow): the frame co-moving with the shaken liquid."""
    return amplitude * ((1.0 - math.cos(omega * t)) / omega
                        + eps * math.sin(2.0 * omega * t) / (2.0 * omega))


def displacement_amplitude(amplitude: float, omega: float, eps: float) -> float:
    """The largest deviation of the displacement from its mean U/w over a period: at most
    |U| (1 + |eps|/2) / w (the two terms' amplitudes added)."""
    return abs(amplitude) * (1.0 + 0.5 * abs(eps)) / omega


def displacement(t, amplitude: float, omega: float, eps: float):
    """int_0^t u0(t') dt' (numpy, vectorised; the formula of :func:`displacement_at`)."""
    t = np.asarray(t, dtype=float)
    return amplitude * ((1.0 - np.cos(omega * t)) / omega + eps * np.sin(2.0 * omega * t)
                        / (2.0 * omega))
