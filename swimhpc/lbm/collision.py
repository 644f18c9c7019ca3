"""Collision operators of one node, BGK and MRT with Guo forcing (section 2.3 of the paper).

A collision is a small jitted function of one node's populations, held in the fused kernel's
row buffer (:mod:`swimhpc.lbm.stream`):

    impl(rb, k, idx, fx, fy, fz, par) -> (rho, ux, uy, uz)

``rb[q * RB + k]`` (q = 0..18) are the node's shifted populations h_q = f_q - w_q after
streaming; the function overwrites them with the post-collision values. ``idx`` is the node's
flat index (x * ny + y) * nz + z into the (nx, ny, nz) grid (for operators that read a field:
the variable-density scheme of the capsules), (fx, fy, fz) the force density on the node,
``par`` the operator's parameters: a ``typing.NamedTuple`` whose *class* selects the
operator. It returns the density and the physical velocity u = (sum c f + F/2)/rho.

The fused kernel calls :func:`collide`, which numba resolves at compile time from the type of
``par`` through :data:`REGISTRY`; an operator is added with :func:`register` (its module,
its parameter class, its function) and never by editing the kernel. See docs/lbm.md,
"Internals: how a coupling plugs in".

Equations (lattice units, Delta t = 1, c_s^2 = 1/3):

* Guo et al. (2002) forcing: S_q = w_q [3 (c_q - u) + 9 (c_q . u) c_q] . F,
  u = (sum_q c_q f_q + F/2)/rho.
* BGK: f*_q = f_q - omega (f_q - f_q^eq) + (1 - omega/2) S_q, omega = 1/tau, written as
  f* = f - omega g + S with g = f - f^eq + S/2 (the non-equilibrium part including the half
  force).
* MRT (d'Humieres et al. 2002 moment set, as used by Premnath & Abraham 2007 and by the paper
  for the capsules): m = M f, f* = f - M^-1 S_rel (m - m^eq) + M^-1 (I - S_rel/2) M S.
  With the shear moments relaxed at omega this is the BGK update minus
  sum_k (s_k - omega) d_k M_k / |M_k|^2 over the ten other non-conserved moments k, with
  d_k = M_k . g (the rows of M are orthogonal). Equal rates give the BGK update bit for bit.
  The equilibrium moments are those of the BGK f^eq (d'Humieres' w_eps = 3, w_epsj = -11/2,
  w_xx = -1/2), so MRT and BGK share one equilibrium.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from swimhpc.compiled import njit
from swimhpc.lbm.lattice import CS2, PAIR_OPP, PAIRS, C, CX, CY, CZ, Q, W
from swimhpc.lbm.rates import mrt_rates

#: pitch (elements) of one population's row in the row buffer; a chunk of a row holds at
#: most CHUNK nodes. 264 elements: 19 rows of a buffer do not share L1 sets (measured in
#: benchmarks/lbm_speed.py).
RB = 264
CHUNK = 256

# ---------------------------------------------------------------------------------------
# the MRT moment basis, built from its polynomials (d'Humieres et al. 2002, eq. (9))


def _basis() -> tuple[np.ndarray, tuple[str, ...]]:
    cx, cy, cz = (C[:, a].astype(float) for a in range(3))
    c2 = cx * cx + cy * cy + cz * cz
    rows = (
        ("rho", np.ones(Q)),
        ("e", 19.0 * c2 - 30.0),
        ("eps", (21.0 * c2 * c2 - 53.0 * c2 + 24.0) / 2.0),
        ("jx", cx), ("qx", (5.0 * c2 - 9.0) * cx),
        ("jy", cy), ("qy", (5.0 * c2 - 9.0) * cy),
        ("jz", cz), ("qz", (5.0 * c2 - 9.0) * cz),
        ("pxx", 3.0 * cx * cx - c2), ("pixx", (3.0 * c2 - 5.0) * (3.0 * cx * cx - c2)),
        ("pww", cy * cy - cz * cz), ("piww", (3.0 * c2 - 5.0) * (cy * cy - cz * cz)),
        ("pxy", cx * cy), ("pyz", cy * cz), ("pxz", cx * cz),
        ("mx", (cy * cy - cz * cz) * cx), ("my", (cz * cz - cx * cx) * cy),
        ("mz", (cx * cx - cy * cy) * cz),
    )
    return np.array([r for _, r in rows]), tuple(n for n, _ in rows)


M, MOMENTS = _basis()
#: the non-conserved moments that do not carry the shear stress, and the name of the rate
#: (numerics key suffix) that relaxes each
FREE = ("e", "eps", "qx", "qy", "qz", "pixx", "piww", "mx", "my", "mz")
FREE_RATE = ("e", "eps", "q", "q", "q", "pi", "pi", "m", "m", "m")
#: the shear-stress moments, relaxed at omega = 1/tau (they set the viscosity)
SHEAR = ("pxx", "pww", "pxy", "pyz", "pxz")
MF = np.ascontiguousarray(M[[MOMENTS.index(n) for n in FREE]])
#: parity of the free moments under c -> -c (the MRT loop relies on this order)
FREE_EVEN = (True, True, False, False, False, True, True, False, False, False)
MF_NORM2 = (MF * MF).sum(axis=1)
MF.setflags(write=False)
MF_NORM2.setflags(write=False)
from swimhpc.lbm.lattice import OPP as _OPP  # noqa: E402

assert all(np.array_equal(MF[i][_OPP], MF[i] if even else -MF[i])
           for i, even in enumerate(FREE_EVEN))
M.setflags(write=False)

# ---------------------------------------------------------------------------------------
# parameters (their class selects the operator)


class BGK(NamedTuple):
    """Single relaxation time: omega = 1/tau."""

    omega: float


class MRT(NamedTuple):
    """Multiple relaxation times: omega = 1/tau on the shear moments, and for each of the ten
    moments in :data:`FREE` the coefficient (s_k - omega) / |M_k|^2."""

    omega: float
    coef: np.ndarray


def mrt_parameters(tau: float, rates: dict[str, float]) -> MRT:
    """MRT parameters from tau and the free rates by name (``e, eps, q, pi, m``)."""
    omega = 1.0 / tau
    coef = np.array([(rates[r] - omega) / n for r, n in zip(FREE_RATE, MF_NORM2)])
    return MRT(omega, coef)


def parameters(numerics):
    """The collision parameters of a scene's ``numerics`` (BGK or MRT)."""
    tau = numerics["tau"]
    if numerics["collision"] == "bgk":
        return BGK(1.0 / tau)
    return mrt_parameters(tau, mrt_rates(numerics))


# ---------------------------------------------------------------------------------------
# the operators


# Every loop over the 9 pairs of opposite velocities is written out as 9 calls with a
# constant pair index p (PAIRS[p], OPP[PAIRS[p]] and the weights then fold to constants):
# a loop over them is too long for LLVM's unroller, and the rolled loop is several times
# slower (benchmarks/lbm_speed.py --collision-forms; figures in benchmarks/RESULTS.md).


@njit(inline="always")
def _moments_pair(rb, k, p, acc):
    q = PAIRS[p]
    hq = np.float64(rb[q * RB + k])     # float32 populations: sum in float64
    ho = np.float64(rb[PAIR_OPP[p] * RB + k])
    d = hq - ho
    return (acc[0] + hq + ho, acc[1] + CX[q] * d, acc[2] + CY[q] * d, acc[3] + CZ[q] * d)


@njit(inline="always")
def node_moments(buf, stride, k):
    """(sum_q h_q, sum_q c_q h_q) = (drho, jx, jy, jz) of one node whose 19 populations lie
    at buf[q * stride + k] (a row buffer: stride RB; the planes: stride pitch), summed in
    float64. A loop over q, for the diagnostics (stream.plane_stats, velocity_field); the fused
    step's collisions use the unrolled pairs of :func:`velocity`. A non-finite population
    makes drho non-finite."""
    drho = 0.0
    jx = 0.0
    jy = 0.0
    jz = 0.0
    for q in range(19):
        h = np.float64(buf[q * stride + k])
        drho += h
        jx += CX[q] * h
        jy += CY[q] * h
        jz += CZ[q] * h
    return drho, jx, jy, jz


@njit(inline="always")
def node_force(fx0, fy0, fz0, field, idx):
    """The force on the flat node ``idx``: the drive (fx0, fy0, fz0) plus the force field
    (x, y, z interleaved; None: no field, folded away at compile time)."""
    if field is None:
        return fx0, fy0, fz0
    return fx0 + field[3 * idx], fy0 + field[3 * idx + 1], fz0 + field[3 * idx + 2]


@njit(inline="always")
def moment_sums(rb, k):
    """(sum_q h_q, sum_q c_q h_q) = (drho, jx, jy, jz) of the node k of a row buffer, over
    the unrolled pairs, summed in float64."""
    acc = (np.float64(rb[k]), 0.0, 0.0, 0.0)
    acc = _moments_pair(rb, k, 0, acc)
    acc = _moments_pair(rb, k, 1, acc)
    acc = _moments_pair(rb, k, 2, acc)
    acc = _moments_pair(rb, k, 3, acc)
    acc = _moments_pair(rb, k, 4, acc)
    acc = _moments_pair(rb, k, 5, acc)
    acc = _moments_pair(rb, k, 6, acc)
    acc = _moments_pair(rb, k, 7, acc)
    return _moments_pair(rb, k, 8, acc)


@njit(inline="always")
def velocity(rb, k, fx, fy, fz):
    """(rho, drho, ux, uy, uz) of the node k of a row buffer; drho = rho - 1 = sum h."""
    drho, jx, jy, jz = moment_sums(rb, k)
    rho = 1.0 + drho
    inv = 1.0 / rho
    return rho, drho, (jx + 0.5 * fx) * inv, (jy + 0.5 * fy) * inv, (jz + 0.5 * fz) * inv


@njit(inline="always")
def pair_terms(q, rho, drho, ux, uy, uz, usq, fx, fy, fz):
    """For the pair (q, OPP[q]): even and odd parts of the shifted equilibrium
    f^eq - w = w [(rho - 1) + rho (3 c.u + 9/2 (c.u)^2 - 3/2 u^2)] and of Guo's source
    S = w [3 (c - u) + 9 (c.u) c] . F; the values of q are even + odd, of OPP[q] even - odd.
    Returns (eq_even, eq_odd, s_even, s_odd)."""
    w = W[q]
    cx = CX[q]
    cy = CY[q]
    cz = CZ[q]
    cu = cx * ux + cy * uy + cz * uz
    cf = cx * fx + cy * fy + cz * fz
    uf = ux * fx + uy * fy + uz * fz
    return (w * (drho + rho * (4.5 * cu * cu - usq)), w * rho * 3.0 * cu,
            w * (9.0 * cu * cf - 3.0 * uf), w * 3.0 * cf)


@njit(inline="always")
def rest_terms(rho, drho, ux, uy, uz, usq, fx, fy, fz):
    """Shifted equilibrium and Guo source of the rest population (c = 0)."""
    w = W[0]
    return w * (drho - rho * usq), -3.0 * w * (ux * fx + uy * fy + uz * fz)


@njit(inline="always")
def bgk_pair(rb, k, p, rho, drho, ux, uy, uz, usq, fx, fy, fz, omega):
    """BGK update of the pair p. Returns the pair's non-equilibrium parts
    (g_q + g_o, g_q - g_o) (for MRT)."""
    eq_e, eq_o, s_e, s_o = pair_terms(PAIRS[p], rho, drho, ux, uy, uz, usq, fx, fy, fz)
    return relax_pair(rb, k, p, eq_e, eq_o, s_e, s_o, omega)


@njit(inline="always")
def relax_pair(rb, k, p, eq_e, eq_o, s_e, s_o, omega):
    """f* = f - omega g + S for the pair p, g = f - f^eq + S/2, from the even and odd parts
    of the shifted equilibrium and of the source (the values of PAIRS[p] are even + odd, of
    its opposite even - odd). Returns (g_q + g_o, g_q - g_o)."""
    q = PAIRS[p]
    o = PAIR_OPP[p]
    hq = np.float64(rb[q * RB + k])
    ho = np.float64(rb[o * RB + k])
    gq = hq - (eq_e + eq_o) + 0.5 * (s_e + s_o)
    go = ho - (eq_e - eq_o) + 0.5 * (s_e - s_o)
    rb[q * RB + k] = hq - omega * gq + (s_e + s_o)
    rb[o * RB + k] = ho - omega * go + (s_e - s_o)
    return gq + go, gq - go


@njit(inline="always")
def bgk_rest(rb, k, rho, drho, ux, uy, uz, usq, fx, fy, fz, omega):
    """BGK update of the rest population; returns its non-equilibrium part g_0."""
    eq0, s0 = rest_terms(rho, drho, ux, uy, uz, usq, fx, fy, fz)
    h = np.float64(rb[k])
    g = h - eq0 + 0.5 * s0
    rb[k] = h - omega * g + s0
    return g


@njit(inline="always")
def bgk(rb, k, idx, fx, fy, fz, par):
    rho, drho, ux, uy, uz = velocity(rb, k, fx, fy, fz)
    usq = 1.5 * (ux * ux + uy * uy + uz * uz)
    om = par.omega
    bgk_rest(rb, k, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 0, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 1, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 2, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 3, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 4, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 5, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 6, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 7, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    bgk_pair(rb, k, 8, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    return rho, ux, uy, uz


@njit(inline="always")
def project_pair(d, q, ge, gd):
    """Add the pair's parts to the free moments d_k = M_k . g: an even moment (FREE_EVEN)
    sees g_q + g_o, an odd one g_q - g_o."""
    return (d[0] + MF[0, q] * ge, d[1] + MF[1, q] * ge, d[2] + MF[2, q] * gd,
            d[3] + MF[3, q] * gd, d[4] + MF[4, q] * gd, d[5] + MF[5, q] * ge,
            d[6] + MF[6, q] * ge, d[7] + MF[7, q] * gd, d[8] + MF[8, q] * gd,
            d[9] + MF[9, q] * gd)


@njit(inline="always")
def rest_moments(g0):
    """The free moments d_k of the rest population's non-equilibrium part g_0 (the start
    of the sums that :func:`project_pair` completes)."""
    return (MF[0, 0] * g0, MF[1, 0] * g0, 0.0, 0.0, 0.0, MF[5, 0] * g0, MF[6, 0] * g0,
            0.0, 0.0, 0.0)


@njit(inline="always")
def _mrt_pair(rb, k, p, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d):
    ge, gd = bgk_pair(rb, k, p, rho, drho, ux, uy, uz, usq, fx, fy, fz, om)
    return project_pair(d, PAIRS[p], ge, gd)


@njit(inline="always")
def _correct_pair(rb, k, p, a):
    """f_q -= sum_k a_k M_kq for the pair p, a_k = (s_k - omega) d_k / |M_k|^2."""
    q = PAIRS[p]
    even = a[0] * MF[0, q] + a[1] * MF[1, q] + a[5] * MF[5, q] + a[6] * MF[6, q]
    odd = (a[2] * MF[2, q] + a[3] * MF[3, q] + a[4] * MF[4, q] + a[7] * MF[7, q]
           + a[8] * MF[8, q] + a[9] * MF[9, q])
    rb[q * RB + k] -= even + odd
    rb[PAIR_OPP[p] * RB + k] -= even - odd


@njit(inline="always")
def relax_free(rb, k, d, c):
    """The MRT correction of a BGK update: h_q -= sum_k c_k d_k M_kq over the free moments
    (c_k = (s_k - omega) / |M_k|^2, :class:`MRT`.coef; d_k = M_k . g)."""
    a = (c[0] * d[0], c[1] * d[1], c[2] * d[2], c[3] * d[3], c[4] * d[4], c[5] * d[5],
         c[6] * d[6], c[7] * d[7], c[8] * d[8], c[9] * d[9])
    rb[k] -= a[0] * MF[0, 0] + a[1] * MF[1, 0] + a[5] * MF[5, 0] + a[6] * MF[6, 0]
    _correct_pair(rb, k, 0, a)
    _correct_pair(rb, k, 1, a)
    _correct_pair(rb, k, 2, a)
    _correct_pair(rb, k, 3, a)
    _correct_pair(rb, k, 4, a)
    _correct_pair(rb, k, 5, a)
    _correct_pair(rb, k, 6, a)
    _correct_pair(rb, k, 7, a)
    _correct_pair(rb, k, 8, a)


@njit(inline="always")
def mrt(rb, k, idx, fx, fy, fz, par):
    """BGK's update, then minus sum_k (s_k - omega) d_k M_k / |M_k|^2 over the free moments
    (d_k = M_k . g, g the non-equilibrium part with the half force)."""
    rho, drho, ux, uy, uz = velocity(rb, k, fx, fy, fz)
    usq = 1.5 * (ux * ux + uy * uy + uz * uz)
    om = par.omega
    d = rest_moments(bgk_rest(rb, k, rho, drho, ux, uy, uz, usq, fx, fy, fz, om))
    d = _mrt_pair(rb, k, 0, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 1, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 2, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 3, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 4, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 5, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 6, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 7, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    d = _mrt_pair(rb, k, 8, rho, drho, ux, uy, uz, usq, fx, fy, fz, om, d)
    relax_free(rb, k, d, par.coef)
    return rho, ux, uy, uz


# ---------------------------------------------------------------------------------------
# dispatch by parameter type

#: parameter class -> jitted operator with the signature of the module docstring
REGISTRY: dict[type, object] = {}


def register(params: type, impl) -> None:
    """Make ``impl`` (an ``@njit(inline="always")`` function with the
    signature above) the collision of parameter class ``params`` (a ``typing.NamedTuple``).
    Register at import of the module that defines them, before a kernel is compiled."""
    REGISTRY[params] = impl


register(BGK, bgk)
register(MRT, mrt)


def collide(rb, k, idx, fx, fy, fz, par):  # pragma: no cover - only its overload runs
    """Collision of node k of the row buffer with the operator selected by type(par)."""
    raise NotImplementedError("collide() runs inside jitted kernels only")


@overload(collide, inline="always")
def _collide(rb, k, idx, fx, fy, fz, par):
    if isinstance(par, types.BaseNamedTuple) and par.instance_class in REGISTRY:
        return REGISTRY[par.instance_class].py_func
    return None


assert abs(CS2 - 1.0 / 3.0) < 1e-15  # the factors 3 and 9 above are 1/c_s^2 and 1/c_s^4
