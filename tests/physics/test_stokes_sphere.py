"""Exact one-sphere results (Stokes 1851): limits that pin the frequency response down."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swimhpc.physics import stokes_sphere as ss
from swimhpc.physics.two_drag import amplitude_phase

A, ETA, RHO_F, RHO = 0.1, 100.0, 240.0, 3600.0
V = 4.0 / 3.0 * math.pi * A ** 3
SPHERE = dict(m=RHO * V, m_f=RHO_F * V, zeta=6 * math.pi * ETA * A, radius=A, nu=ETA / RHO_F)
OMEGA = 2 * math.pi / 0.4


def test_without_basset_it_is_the_constant_drag_model_with_added_mass():
    amp, phase = ss.amplitude_phase(OMEGA, **SPHERE, basset=False)
    M, Mf = SPHERE["m"] + SPHERE["m_f"] / 2, 1.5 * SPHERE["m_f"]
    A2, phi2 = amplitude_phase(SPHERE["zeta"], M, Mf, OMEGA)
    assert amp == pytest.approx(float(A2), rel=1e-13)
    assert phase == pytest.approx(float(phi2), rel=1e-13)


def test_neutral_sphere_follows_the_liquid():
    neutral = dict(SPHERE, m=SPHERE["m_f"])
    assert ss.transfer(OMEGA, **neutral) == pytest.approx(1.0, abs=1e-14)


def test_basset_increases_the_drag_like_a_thinner_stokes_layer():
    h_b = ss.transfer(OMEGA, **SPHERE)
    h_0 = ss.transfer(OMEGA, **SPHERE, basset=False)
    # the Basset force couples the sphere more strongly to the liquid: |V/U| closer to 1
    assert abs(1 - h_b) < abs(1 - h_0)
    # low frequency: everything follows the liquid
    assert ss.transfer(1e-8, **SPHERE) == pytest.approx(1.0, abs=1e-6)


def test_periodic_velocity_superposes_two_harmonics():
    t = np.linspace(0, 0.4, 7)
    v = ss.periodic_velocity(t, 2.0, OMEGA, 0.5, **SPHERE)
    h1, h2 = ss.transfer(OMEGA, **SPHERE), ss.transfer(2 * OMEGA, **SPHERE)
    ref = 2.0 * (np.imag(h1 * np.exp(1j * OMEGA * t)) + 0.5 * np.real(h2 * np.exp(2j * OMEGA * t)))
    np.testing.assert_allclose(v, ref, rtol=1e-14)


def test_settling_asymptote():
    assert ss.settling_asymptote(1e12, A, ETA / RHO_F) == pytest.approx(1.0, abs=1e-6)
    assert ss.terminal_velocity(SPHERE["m"], SPHERE["m_f"], SPHERE["zeta"], 0.21) < 0
