"""Exact results for one sphere of the Maxey-Riley equations (Stokes 1851, Basset 1888).

A sphere of mass m, displaced fluid mass m_f, radius a and Stokes drag zeta = 6 pi eta a in the
uniform flow u0(t) obeys (eqs. fd0, fd1, newton of the paper with u_i = u0)

    m dv/dt = m_f du0/dt - (m_f/2) d(v - u0)/dt - zeta (v - u0)
              - 6 pi eta a^2 int d(v - u0)/dtau / sqrt(pi nu (t - tau)) dtau - (m - m_f) g.

**Frequency response.** For u0 = U e^{i w t} on the periodic orbit, int_{-inf}^t e^{i w tau}
(i w) / sqrt(t - tau) dtau = sqrt(pi i w) e^{i w t}, so the Basset force is
zeta a sqrt(i w / nu) (V - U) e^{i w t} (Stokes 1851) and the slip W = V - U obeys

    W [i w (m + m_f/2) + zeta (1 + a sqrt(i w / nu))] = i w (m_f - m) U.

:func:`transfer` returns V/U; each term can be switched off as in the solver.

**Settling from rest** under the weight (m - m_f) g: at long times the Basset memory of the
start-up acceleration gives v(t) = v_T (1 - a / sqrt(pi nu t) + O(t^{-3/2}))
(:func:`settling_asymptote`), v_T = -(m - m_f) g / zeta.
"""

from __future__ import annotations

import numpy as np


def transfer(omega, m, m_f, zeta, radius, nu, basset=True, added_mass=True,
             fluid_acceleration=True):
    """Complex V/U of a sphere in the flow U e^{i omega t} (periodic orbit)."""
    iw = 1j * np.asarray(omega, dtype=float)
    m_add = 0.5 * m_f if added_mass else 0.0
    drive = (m_f if fluid_acceleration else 0.0) + m_add
    z = zeta * (1.0 + (radius * np.sqrt(iw / nu) if basset else 0.0))
    # (m + m_add) iw V = drive iw U - z (V - U)
    return (drive * iw + z) / ((m + m_add) * iw + z)


def periodic_velocity(t, amplitude, omega, eps, **sphere):
    """v(t) on the periodic orbit for u0 = U [sin wt + eps cos 2wt] (superposition)."""
    t = np.asarray(t, dtype=float)
    h1 = transfer(omega, **sphere)
    h2 = transfer(2.0 * omega, **sphere)
    return amplitude * (np.imag(h1 * np.exp(1j * omega * t))
                        + eps * np.real(h2 * np.exp(2j * omega * t)))


def amplitude_phase(omega, **sphere):
    """A/U and phi of v = A sin(wt + phi) for u0 = U sin wt."""
    h = transfer(omega, **sphere)
    return float(np.abs(h)), float(np.angle(h))


def terminal_velocity(m, m_f, zeta, g):
    return -(m - m_f) * g / zeta


def settling_asymptote(t, radius, nu):
    """v(t)/v_T at long times after release from rest: 1 - a / sqrt(pi nu t)."""
    return 1.0 - radius / np.sqrt(np.pi * nu * np.asarray(t, dtype=float))
