"""History kernels: exponential fits and the Markovian recursion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swimhpc.beads import history
from swimhpc.physics import dynamic_oseen


def test_basset_fit_improves_with_terms():
    errs = [history.basset_exponentials(2.5e-4, 24.0, k)[2] for k in (4, 8, 16)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.02          # relative error of s^-1/2 on [h, t_end]


def test_oseen_fit_improves_with_terms_and_matches_the_kernel():
    nu = 100 / 240
    out = [history.oseen_exponentials(2.5e-4, 24.0, k, nu, 0.1, 4.0) for k in (8, 16, 24)]
    errs = [o[-1] for o in out]
    assert errs[0] > errs[1] > errs[2]
    lam, ln0, dln, cp, cq, err = out[-1]
    i = 100
    r = math.exp(ln0 + i * dln)
    for s in (1e-3, 0.05, 1.0):
        p, q = dynamic_oseen.kernel(r, s, nu)
        fit_p = float(np.sum(cp[i] * np.exp(-lam * s)))
        scale = 1.0 / (8 * math.pi * nu * r) / s      # steady integral per unit lag
        assert abs(fit_p - p) < 5e-3 * scale


def test_markovian_recursion_equals_direct_convolution():
    """S(t_n) = e^{-lam h} S(t_{n-1}) + g_{n-1} (1 - e^{-lam h}) / lam is the exact integral of
    a piecewise-constant signal against e^{-lam (t_n - t')}."""
    h, lam = 0.01, 7.0
    g = np.sin(np.arange(50) * 0.3)
    S = 0.0
    for n in range(1, 51):
        S = math.exp(-lam * h) * S + g[n - 1] * (1 - math.exp(-lam * h)) / lam
    tn = 50 * h
    direct = sum(g[m] * (math.exp(-lam * (tn - (m + 1) * h)) - math.exp(-lam * (tn - m * h)))
                 / lam for m in range(50))
    assert S == pytest.approx(direct, rel=1e-12)
