"""Numba kernels of the bead model, one per *structure* (which effects are on).

:func:`build` is an ``lru_cache`` factory (after PyMPDATA's stepper): it takes a
:class:`Structure` -- booleans and small integers that say which terms exist -- and returns a
jitted ``run`` function. The flags are closure constants, so a term that is off is removed by
the compiler; every physical number arrives as an argument (``par``, the per-bead arrays and
the fitted history coefficients), so a parameter sweep never recompiles.

Equations per bead i (section 2.2 and appendix A of the paper), slip w_i = v_i - u_i:

    m_i dv_i/dt = F_i^(0) + F_i^(1) + F_i^(P)                                   (eq. newton)
    F_i^(0) = m_f du0/dt                                                          (eq. fd0)
    F_i^(1) = -(m_f/2) (dv_i/dt - du0/dt) - zeta w_i - c_B [2 sqrt(h) (dv_i/dt - du0/dt)
              + int_0^{t-h} w_i'(tau) / sqrt(t - tau) dtau (+ w_i(0)/sqrt(t))]      (eq. fd1)
    u_i = u0 + d_i,  d_i = -sum_{j != i} M_ij F_j^(1) - (history part)           (eq. ui)

with c_B = 6 pi eta a^2 / sqrt(pi nu), M_ij the steady Oseen or RPY tensor, or for the dynamic
Oseen tensor (1/rho_f) int_0^h H(r_ij, s) ds (newest interval, implicit) plus the convolution
over older lags (module :mod:`swimhpc.beads.history`). The instantaneous (implicitly solved)
part of the disturbance is quasi-steady: its acceleration is neglected in F^(0), the added
mass and the Basset term (du_i/dt ~ du0/dt, and the Basset memory integrates the slip
v_i - u0 - d_i^hist). The Stokes drag uses the full slip v_i - u_i. Letting the Basset memory
see the instantaneous part makes an algebraic loop of gain ~ c_B/(zeta sqrt(h)) that is
unstable under steady Oseen and RPY. Eliminating dv_i/dt with eq. (newton) gives
one linear system per stage for the forces G_i = F_i^(1):

    (1 + (mu + kappa)/m_i) G_i + zeta sum_j M_ij G_j
        = -(mu + kappa) ((F0_i + FP_i)/m_i - du0/dt) - zeta (v_i - u0 - d_i^hist) - c_B I_i,

mu = m_f/2 (added mass), kappa = 2 c_B sqrt(h): added mass and the newest Basset interval are
implicit, so light beads (rho_p/rho_f -> 0.05) stay stable.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import math
import os
import sys
import textwrap
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from swimhpc.beads import terms
from swimhpc.physics import dynamic_oseen, oseen_tensor, shaking

# indices into the parameter vector ``par``
(DT, U, OMEGA, EPS, G, ZETA, CB, RHO_F, NU, ETA, RADIUS, SPRING_C, BOND, KAPPA, SLIP_JUMP,
 MIN_DIST, MAX_LEN, M_F, ENERGY_TOL, WINDOW, PERIOD_STEPS, R_LN0, R_DLN, T0, NPAR) = range(25)

HYDRO = {"none": 0, "oseen": 1, "rpy": 2, "dynamic-oseen": 3}
SCHEMES = {"full": 0, "window": 1, "exponential": 2}
SEPARATIONS = {"current": 0, "retarded": 1, "retarded-comoving": 2}
#: status codes of a run, and the check each names
CHECKS = ("ok", "nan", "overlap", "stretch", "mobility", "energy")


class Structure(NamedTuple):
    """The compile key: which terms exist. No physical numbers here."""

    hydro: int
    basset: bool
    scheme: int
    separation: int
    springs: bool
    bending: bool
    gravity: bool
    fluid_acceleration: bool
    added_mass: bool
    stokes_drag: bool


@numba.njit(cache=True)
def solve_in_place(A, b):
    """Gaussian elimination with partial pivoting; b is overwritten by the solution."""
    n = b.shape[0]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        piv = A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] / piv
            if f != 0.0:
                for j in range(k, n):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= A[k, j] * b[j]
        b[k] = s / A[k, k]


@numba.njit(cache=True)
def cholesky_factor_in_place(A) -> bool:
    """Cholesky factor of a symmetric matrix into its lower triangle. Returns False (A
    spoilt) if A is not positive definite (a NaN pivot counts as not positive)."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= A[i, k] * A[j, k]
            A[i, j] = t / d
    return True


@numba.njit(cache=True)
def stage_matrix(M, zeta, implicit_mass, mass, out):
    """out = zeta M + diag(1 + implicit_mass / m_i): the matrix of the per-stage implicit
    solve (added mass and newest Basset interval on the left, coupling through M)."""
    n3 = out.shape[0]
    for p in range(n3):
        for q in range(n3):
            out[p, q] = zeta * M[p, q]
    for i in range(n3 // 3):
        diag = 1.0 + implicit_mass / mass[i]
        for d in range(3):
            out[3 * i + d, 3 * i + d] += diag


@numba.njit(cache=True)
def cholesky_solve_in_place(A, b) -> bool:
    """Solve A x = b for symmetric A by Cholesky (lower triangle of A overwritten, b becomes
    x). Returns False, with A and b spoilt, if A is not positive definite."""
    n = b.shape[0]
    if not cholesky_factor_in_place(A):
        return False
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]
    return True


@numba.njit(cache=True, inline="always")
def liquid_displacement(t, amplitude, omega, eps):
    """int_0^t u0 (eq. flow): the frame co-moving with the shaken liquid."""
    return amplitude * ((1.0 - math.cos(omega * t)) / omega
                        + eps * math.sin(2.0 * omega * t) / (2.0 * omega))


@numba.njit(cache=True, inline="always")
def _sqrt_gap(a, b):
    """sqrt(a) - sqrt(b) without cancellation (a >= b >= 0)."""
    return (a - b) / (math.sqrt(a) + math.sqrt(b))


@numba.njit(cache=True, inline="always")
def _add_tensor_block(M, i, j, a, c, rx, ry, rz, scale):
    """M[3i:3i+3, 3j:3j+3] += scale (a 1 + c r_hat r_hat)."""
    rh = (rx, ry, rz)
    for p in range(3):
        for q in range(3):
            v = c * rh[p] * rh[q]
            if p == q:
                v += a
            M[3 * i + p, 3 * j + q] += scale * v


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _pair_sums(cp0, cp1, cq0, cq1, fr, Zj, Zi, rx, ry, rz):
    """sum_k of the interpolated exponential-fit coefficients times the accumulators of beads
    j and i (Z[., d, k]): the flows at i and at j of one pair. Reassociation lets the compiler
    vectorise the sums over k (results change at round-off only)."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    bx = 0.0
    by = 0.0
    bz = 0.0
    pa = 0.0
    pb = 0.0
    g = 1.0 - fr
    for k in range(cp0.shape[0]):
        cpk = g * cp0[k] + fr * cp1[k]
        cqk = g * cq0[k] + fr * cq1[k]
        zj0 = Zj[0, k]
        zj1 = Zj[1, k]
        zj2 = Zj[2, k]
        zi0 = Zi[0, k]
        zi1 = Zi[1, k]
        zi2 = Zi[2, k]
        ax += cpk * zj0
        ay += cpk * zj1
        az += cpk * zj2
        bx += cpk * zi0
        by += cpk * zi1
        bz += cpk * zi2
        pa += cqk * (rx * zj0 + ry * zj1 + rz * zj2)
        pb += cqk * (rx * zi0 + ry * zi1 + rz * zi2)
    return ax, ay, az, bx, by, bz, pa, pb


@lru_cache(maxsize=None)
def build(st: Structure):
    """Return the jitted ``run`` for one structure (cached per structure in the process, and
    on disk across processes through :func:`cached_module`; the closure of
    :func:`build_closure` if the disk cache is off or cannot be written)."""
    if cache_dir() is not None:
        try:
            return cached_module(st).run
        except OSError:
            pass
    return build_closure(st)


#: environment variable: directory of the generated kernel modules and their numba cache
#: ("off" or "0": no disk cache, closures only)
CACHE_ENV = "SWIMHPC_BEADS_CACHE"


def cache_dir() -> Path | None:
    value = os.environ.get(CACHE_ENV)
    if value is None:
        return Path.home() / ".cache" / "swimhpc" / "beads_kernels"
    if value.strip().lower() in ("", "0", "off", "false", "no"):
        return None
    return Path(value)


def generated_source(st: Structure) -> str:
    """The body of :func:`build_closure` as a module: the structure's flags become module
    constants, the inner kernels top-level ``@numba.njit(cache=True)`` functions. Numba's disk
    cache cannot serve the closures themselves: its index key hashes the pickled closure
    cells, and the cells holding the inner dispatchers pickle differently in every process."""
    lines = inspect.getsource(build_closure).splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("def build_closure"))
    body = lines[start + 1:]
    if body[0].strip().startswith('"""'):
        body = body[1:]
    assert body[-1].strip() == "return run", body[-1]
    text = textwrap.dedent("\n".join(body[:-1]))
    text = text.replace("@numba.njit\n", "@numba.njit(cache=True)\n")
    # the cached machine code embeds the called kernels: hash their modules' sources too, so
    # that editing any of them gives a new module (numba only checks the caller's file)
    sources = hashlib.sha256("".join(
        inspect.getsource(m) for m in (sys.modules[__name__], terms, dynamic_oseen, oseen_tensor,
                                       shaking)).encode()).hexdigest()
    head = (f'"""Generated by swimhpc.beads.kernels.generated_source for {st!r}; do not edit."""\n'
            f"# sources {sources}\n"
            "from swimhpc.beads import kernels as _kernels\n\n"
            "globals().update({k: v for k, v in vars(_kernels).items()\n"
            "                  if not k.startswith('__') and k != 'st'})\n"
            f"st = _kernels.Structure(*{tuple(st)!r})\n\n")
    return head + text + "\n"


def cached_module(st: Structure):
    """Import (writing it first if needed) the generated kernel module of ``st``; its
    functions use numba's disk cache, so a second process loads instead of compiling."""
    text = generated_source(st)
    digest = hashlib.sha256(text.encode()).hexdigest()[:20]
    name = f"swimhpc_beads_kernel_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(text)
        os.replace(tmp, path)              # atomic: concurrent writers write the same text
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def build_closure(st: Structure):
    """Return the jitted ``run`` for one structure, built as closures over the flags."""
    HYD = st.hydro
    HI = HYD != 0
    DYN = HYD == 3
    BASSET = st.basset
    SCHEME = st.scheme
    SEP = st.separation
    SPRINGS, BENDING, GRAVITY = st.springs, st.bending, st.gravity
    FLUID_ACC, ADDED, DRAG = st.fluid_acceleration, st.added_mass, st.stokes_drag
    HIST = BASSET or DYN
    FULL, WINDOWED, EXPO = SCHEME == 0, SCHEME == 1, SCHEME == 2

    @numba.njit
    def potential_forces(pos, mass, pairs, par, out):
        out[:] = 0.0
        e = 0.0
        if GRAVITY:
            e += terms.weight(pos, mass, par[M_F], par[G], out)
        if SPRINGS:
            e += terms.spring(pos, pairs, par[SPRING_C], par[BOND], out)
        if BENDING:
            e += terms.bending(pos, par[KAPPA], out)
        return e

    @numba.njit
    def slot(m, length):
        return m % length

    @numba.njit
    def basset_history(n, tau, stage, par, whist, w0, bS, bW, tail, out):
        """I_i = int_0^{t-h} w' / sqrt(t - tau) (+ jump), t = t_n + tau.

        On the first stage the accumulators hold S(t_{n-1}); on later stages push_history has
        advanced them to S(t_n), and Z = e^{-lam tau} S(t_n) + g (e^{-lam h} - e^{-lam tau})/lam
        is the same integral."""
        first = stage == 0
        h = par[DT]
        t = n * h + tau
        out[:] = 0.0
        nb = out.shape[0]
        L = whist.shape[0]
        if n >= 1:
            if EXPO:
                # bW[stage, k] = (c_k e1_k, c_k part_k), precomputed (history.stage_weights)
                # k outermost: contiguous rows of bS, the same summation order per (i, d)
                gsum = 0.0
                for k in range(bW.shape[1]):
                    gsum += bW[stage, k, 1]
                    c = bW[stage, k, 0]
                    for i in range(nb):
                        for d in range(3):
                            out[i, d] += c * bS[k, i, d]
                if not first:
                    sn = slot(n, L)
                    sm = slot(n - 1, L)
                    for i in range(nb):
                        for d in range(3):
                            out[i, d] += gsum * (whist[sn, i, d] - whist[sm, i, d]) / h
            elif not first:
                wpart = 2.0 * _sqrt_gap(h + tau, h) / h
                for i in range(nb):
                    for d in range(3):
                        out[i, d] += (whist[slot(n, L), i, d] - whist[slot(n - 1, L), i, d]) * wpart
            if not EXPO:
                    m0 = 0
                    if WINDOWED:
                        m0 = max(0, n - 1 - int(par[WINDOW]))
                    for m in range(m0, n - 1):
                        wgt = 2.0 * _sqrt_gap((n - m) * h + tau, (n - m - 1) * h + tau) / h
                        a = whist[slot(m + 1, L)]
                        b = whist[slot(m, L)]
                        for i in range(nb):
                            for d in range(3):
                                out[i, d] += wgt * (a[i, d] - b[i, d])
                    if WINDOWED and m0 > 0:
                        # tail [0, t_m0] by parts with the mean slip wbar of the period before t_m0
                        cnt = tail[0, 0, 0]
                        sc = 1.0 / math.sqrt(t - m0 * h)
                        st_ = 1.0 / math.sqrt(t)
                        wc = whist[slot(m0, L)]
                        for i in range(nb):
                            for d in range(3):
                                wbar = tail[1, i, d] / cnt
                                out[i, d] += (wc[i, d] - wbar) * sc + (wbar - w0[i, d]) * st_
        if par[SLIP_JUMP] != 0.0:
            # w0 / sqrt(t) of an initial slip, as its mean over the step (all stages): the
            # impulse of the singular start-up force is then exact on every step
            tn = n * h
            jump = 2.0 * _sqrt_gap(tn + h, tn) / h
            for i in range(nb):
                for d in range(3):
                    out[i, d] += w0[i, d] * jump

    @numba.njit
    def interval_weight(rx, ry, rz, sa, sb, nu, gx, gy, gz, scale, out_i):
        """out_i += scale int_{sa}^{sb} H(r, s) ds . g."""
        r = math.sqrt(rx * rx + ry * ry + rz * rz)
        pa, qa = dynamic_oseen.integral(r, sa, nu)
        pb, qb = dynamic_oseen.integral(r, sb, nu)
        P = pb - pa
        Q = qb - qa
        proj = (rx * gx + ry * gy + rz * gz) / (r * r)
        out_i[0] += scale * (P * gx - Q * proj * rx)
        out_i[1] += scale * (P * gy - Q * proj * ry)
        out_i[2] += scale * (P * gz - Q * proj * rz)

    @numba.njit
    def oseen_history(n, tau, stage, par, pos, ghist, phist, oS, oW, cp, cq, tail, Z, out):
        """d_i^hist = -(1/rho_f) sum_j int_0^{t-h} H(r_ij, t - t') G_j(t') dt'."""
        first = stage == 0
        h = par[DT]
        nu = par[NU]
        t = par[T0] + n * h + tau
        scale = -1.0 / par[RHO_F]
        out[:] = 0.0
        nb = pos.shape[0]
        L = ghist.shape[0]
        if n < 1:
            return
        sn = slot(n, L)
        sm = slot(n - 1, L)
        if EXPO:
            K = oW.shape[1]
            # Z[j, d, k] = int_0^{t-h} e^{-lam_k (t - t')} G_jd(t') dt' (k contiguous)
            for k in range(K):
                e1 = oW[stage, k, 0]
                part = 0.5 * oW[stage, k, 1]
                for j in range(nb):
                    for d in range(3):
                        Z[j, d, k] = e1 * oS[k, j, d] + (ghist[sn, j, d] + ghist[sm, j, d]) * part
            for i in range(nb):
                for j in range(i + 1, nb):          # H(r) = H(-r): one table look-up per pair
                    rx = pos[i, 0] - pos[j, 0]
                    ry = pos[i, 1] - pos[j, 1]
                    rz = pos[i, 2] - pos[j, 2]
                    r2 = rx * rx + ry * ry + rz * rz
                    x = (0.5 * math.log(r2) - par[R_LN0]) / par[R_DLN]
                    ix = min(max(int(x), 0), cp.shape[0] - 2)
                    fr = min(max(x - ix, 0.0), 1.0)
                    ax, ay, az, bx, by, bz, pa, pb = _pair_sums(
                        cp[ix], cp[ix + 1], cq[ix], cq[ix + 1], fr, Z[j], Z[i], rx, ry, rz)
                    pa /= r2
                    pb /= r2
                    out[i, 0] += scale * (ax - pa * rx)
                    out[i, 1] += scale * (ay - pa * ry)
                    out[i, 2] += scale * (az - pa * rz)
                    out[j, 0] += scale * (bx - pb * rx)
                    out[j, 1] += scale * (by - pb * ry)
                    out[j, 2] += scale * (bz - pb * rz)
            return
        m0 = 0
        if WINDOWED:
            m0 = max(0, n - 1 - int(par[WINDOW]))
        for i in range(nb):
            for j in range(nb):
                if i == j:
                    continue
                for m in range(m0, n - 1 if first else n):
                    s1 = slot(m, L)
                    s2 = slot(m + 1, L)
                    if m == n - 1:
                        sa = h
                        sb = h + tau
                    else:
                        sa = (n - m - 1) * h + tau
                        sb = (n - m) * h + tau
                    if SEP == 0:
                        rx = pos[i, 0] - pos[j, 0]
                        ry = pos[i, 1] - pos[j, 1]
                        rz = pos[i, 2] - pos[j, 2]
                    else:
                        rx = pos[i, 0] - 0.5 * (phist[s1, j, 0] + phist[s2, j, 0])
                        ry = pos[i, 1] - 0.5 * (phist[s1, j, 1] + phist[s2, j, 1])
                        rz = pos[i, 2] - 0.5 * (phist[s1, j, 2] + phist[s2, j, 2])
                        if SEP == 2:
                            tm = par[T0] + (m + 0.5) * h
                            ry -= (liquid_displacement(t, par[U], par[OMEGA], par[EPS])
                                   - liquid_displacement(tm, par[U], par[OMEGA], par[EPS]))
                    interval_weight(rx, ry, rz, sa, sb, nu,
                                    0.5 * (ghist[s1, j, 0] + ghist[s2, j, 0]),
                                    0.5 * (ghist[s1, j, 1] + ghist[s2, j, 1]),
                                    0.5 * (ghist[s1, j, 2] + ghist[s2, j, 2]), scale, out[i])
                if WINDOWED and m0 > 0:
                    cnt = tail[0, 0, 0]
                    rx = pos[i, 0] - pos[j, 0]
                    ry = pos[i, 1] - pos[j, 1]
                    rz = pos[i, 2] - pos[j, 2]
                    interval_weight(rx, ry, rz, t - m0 * h, t, nu, tail[2, j, 0] / cnt,
                                    tail[2, j, 1] / cnt, tail[2, j, 2] / cnt, scale, out[i])

    @numba.njit
    def coupling(pos, par, M):
        """M_ij: the part of the disturbance that is solved for implicitly (j != i)."""
        nb = pos.shape[0]
        M[:] = 0.0
        h = par[DT]
        for i in range(nb):
            for j in range(i + 1, nb):               # the tensors are even in r
                rx = pos[i, 0] - pos[j, 0]
                ry = pos[i, 1] - pos[j, 1]
                rz = pos[i, 2] - pos[j, 2]
                r = math.sqrt(rx * rx + ry * ry + rz * rz)
                if HYD == 1:
                    a, c = oseen_tensor.oseen(r, par[ETA])
                elif HYD == 2:
                    a, c = oseen_tensor.rpy(r, par[ETA], par[RADIUS])
                else:
                    P, Q = dynamic_oseen.integral(r, h, par[NU])
                    a = P / par[RHO_F]
                    c = -Q / par[RHO_F]
                _add_tensor_block(M, i, j, a, c, rx / r, ry / r, rz / r, 1.0)
                _add_tensor_block(M, j, i, a, c, rx / r, ry / r, rz / r, 1.0)

    @numba.njit
    def evaluate(n, tau, stage, pos, vel, mass, pairs, par, hist, fits, work, Z, rhs_copy,
                 acc, G, w):
        """Accelerations, forces F^(1) and slips at t = t_n + tau (RK stage ``stage``)."""
        whist, ghist, phist, w0, bS, oS, tail = hist
        bW, oW, cp, cq = fits
        FP, Ib, dh, M, M2, rhs = work
        h = par[DT]
        t = par[T0] + n * h + tau
        u0 = shaking.velocity(t, par[U], par[OMEGA], par[EPS])
        du0 = shaking.acceleration(t, par[U], par[OMEGA], par[EPS])
        potential_forces(pos, mass, pairs, par, FP)
        mu = 0.5 * par[M_F] if ADDED else 0.0
        kappa = 2.0 * par[CB] * math.sqrt(h) if BASSET else 0.0
        f0 = par[M_F] * du0 if FLUID_ACC else 0.0
        zeta = par[ZETA] if DRAG else 0.0
        if BASSET:
            basset_history(n, tau, stage, par, whist, w0, bS, bW, tail, Ib)
        if DYN:
            oseen_history(n, tau, stage, par, pos, ghist, phist, oS, oW, cp, cq, tail, Z, dh)
        nb = pos.shape[0]
        for i in range(nb):
            for d in range(3):
                fo = f0 if d == 1 else 0.0
                dd = du0 if d == 1 else 0.0
                uu = u0 if d == 1 else 0.0          # u0 + history part of the disturbance
                if DYN:
                    uu += dh[i, d]
                val = -(mu + kappa) * ((fo + FP[i, d]) / mass[i] - dd) - zeta * (vel[i, d] - uu)
                if BASSET:
                    val -= par[CB] * Ib[i, d]
                rhs[3 * i + d] = val
        if HI:
            # the system D + zeta M is symmetric (M_ij = M_ji, the tensors are even in r) and
            # positive definite in every stable run: Cholesky, Gaussian elimination otherwise
            coupling(pos, par, M)
            stage_matrix(M, zeta, mu + kappa, mass, M2)
            for p in range(3 * nb):
                rhs_copy[p] = rhs[p]
            if not cholesky_solve_in_place(M2, rhs):
                for p in range(3 * nb):
                    rhs[p] = rhs_copy[p]
                stage_matrix(M, zeta, mu + kappa, mass, M2)
                solve_in_place(M2, rhs)
            for i in range(nb):
                for d in range(3):
                    G[i, d] = rhs[3 * i + d]
        else:
            for i in range(nb):
                diag = 1.0 + (mu + kappa) / mass[i]
                for d in range(3):
                    G[i, d] = rhs[3 * i + d] / diag
        for i in range(nb):
            for d in range(3):
                fo = f0 if d == 1 else 0.0
                acc[i, d] = (fo + G[i, d] + FP[i, d]) / mass[i]
                # slip seen by the Basset memory: relative to u0 + the history part of the
                # disturbance (its instantaneous part is quasi-steady, like du_i/dt ~ du0/dt)
                u = u0 if d == 1 else 0.0
                if DYN:
                    u += dh[i, d]
                w[i, d] = vel[i, d] - u

    @numba.njit
    def kinetic(vel, mass, par):
        mu = 0.5 * par[M_F] if ADDED else 0.0
        e = 0.0
        for i in range(vel.shape[0]):
            e += 0.5 * (mass[i] + mu) * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        return e

    @numba.njit
    def energy(pos, vel, mass, pairs, par, FP):
        return potential_forces(pos, mass, pairs, par, FP) + kinetic(vel, mass, par)

    @numba.njit
    def checks(pos, vel, par, pairs, M):
        """Status code (index into CHECKS) and the offending value; 0 = fine."""
        nb = pos.shape[0]
        for i in range(nb):
            for d in range(3):
                if not (math.isfinite(pos[i, d]) and math.isfinite(vel[i, d])):
                    return 1, pos[i, d]
        for i in range(nb):
            for j in range(i + 1, nb):
                r = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                              + (pos[i, 2] - pos[j, 2]) ** 2)
                if r < par[MIN_DIST]:
                    return 2, r
        if SPRINGS:
            for p in range(pairs.shape[0]):
                i = pairs[p, 0]
                j = pairs[p, 1]
                r = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                              + (pos[i, 2] - pos[j, 2]) ** 2)
                if r > par[MAX_LEN]:
                    return 3, r
        if HYD == 1 or HYD == 3:
            # grand mobility 1/zeta + steady Oseen must stay positive definite (appendix A)
            M[:] = 0.0
            for i in range(nb):
                for j in range(nb):
                    if i == j:
                        continue
                    rx = pos[i, 0] - pos[j, 0]
                    ry = pos[i, 1] - pos[j, 1]
                    rz = pos[i, 2] - pos[j, 2]
                    r = math.sqrt(rx * rx + ry * ry + rz * rz)
                    a, c = oseen_tensor.oseen(r, par[ETA])
                    _add_tensor_block(M, i, j, a * par[ZETA], c * par[ZETA], rx / r, ry / r,
                                      rz / r, 1.0)
            for k in range(3 * nb):
                M[k, k] += 1.0
            if not cholesky_factor_in_place(M):  # Cholesky test
                return 4, 0.0
        return 0, 0.0

    @numba.njit
    def push_history(n, par, hist, fits, pos, G, w):
        """Store the samples of t_n; update Markovian accumulators / tail means to t_n."""
        whist, ghist, phist, w0, bS, oS, tail = hist
        bW, oW, cp, cq = fits
        h = par[DT]
        L = whist.shape[0] if BASSET else ghist.shape[0]
        s = slot(n, L)
        if BASSET:
            whist[s] = w
        if DYN:
            ghist[s] = G
            if SEP != 0:
                phist[s] = pos
        if n == 0:
            if BASSET:
                w0[:] = w
            return
        sm = slot(n - 1, L)
        if EXPO:
            last = bW.shape[0] - 1 if BASSET else oW.shape[0] - 1
            if BASSET:
                for k in range(bW.shape[1]):
                    e = bW[last, k, 0]
                    part = bW[last, k, 1] / h
                    for i in range(w.shape[0]):
                        for d in range(3):
                            bS[k, i, d] = e * bS[k, i, d] + part * (whist[s, i, d]
                                                                    - whist[sm, i, d])
            if DYN:
                for k in range(oW.shape[1]):
                    e = oW[last, k, 0]
                    part = 0.5 * oW[last, k, 1]
                    for i in range(G.shape[0]):
                        for d in range(3):
                            oS[k, i, d] = e * oS[k, i, d] + part * (ghist[s, i, d]
                                                                    + ghist[sm, i, d])

    @numba.njit
    def advance_tail(n, par, hist):
        """Before step n: the tail mean covers samples [max(0, m0 - P), m0], m0 = n - 1 - W."""
        whist, ghist, phist, w0, bS, oS, tail = hist
        L = whist.shape[0] if BASSET else ghist.shape[0]
        m0 = n - 1 - int(par[WINDOW])
        if m0 < 1:
            return
        first = 0 if m0 == 1 else m0
        for m in range(first, m0 + 1):
            tail[0, 0, 0] += 1.0
            if BASSET:
                tail[1] += whist[slot(m, L)]
            if DYN:
                tail[2] += ghist[slot(m, L)]
        lo = m0 - int(par[PERIOD_STEPS])
        if lo >= 1:
            tail[0, 0, 0] -= 1.0
            if BASSET:
                tail[1] -= whist[slot(lo - 1, L)]
            if DYN:
                tail[2] -= ghist[slot(lo - 1, L)]

    @numba.njit
    def run(pos, vel, mass, pairs, par, rk_a, rk_b, rk_c, hist, fits, work, stages, n_steps,
            every, rec_t, rec_y, rec_pos, rec_e):
        """Integrate n_steps; record every ``every`` steps. Returns (status, step, value)."""
        nb = pos.shape[0]
        FP, Ib, dh, M, M2, rhs = work
        h = par[DT]
        ns = rk_b.shape[0]
        ypos = np.empty_like(pos)
        yvel = np.empty_like(vel)
        acc = np.empty_like(pos)
        G = np.empty_like(pos)
        w = np.empty_like(pos)
        # accumulators of the exponential dynamic-Oseen history at the stage time
        Z = np.empty((nb, 3, fits[1].shape[1] if (DYN and EXPO) else 0))
        rhs_copy = np.empty(3 * nb if HI else 0)   # right-hand side kept for the fallback solve
        mtot = 0.0
        for i in range(nb):
            mtot += mass[i]
        k = 0
        for n in range(n_steps + 1):
            code, value = checks(pos, vel, par, pairs, M)
            if code != 0:
                return code, n, value
            if par[ENERGY_TOL] < math.inf:
                ke = kinetic(vel, mass, par)
                if ke > par[ENERGY_TOL]:
                    return 5, n, ke
            if n % every == 0 and k < rec_t.shape[0]:
                yc = 0.0
                for i in range(nb):
                    yc += mass[i] * pos[i, 1]
                rec_t[k] = par[T0] + n * h
                rec_y[k] = yc / mtot
                rec_pos[k] = pos
                rec_e[k] = energy(pos, vel, mass, pairs, par, FP)
                k += 1
            if n == n_steps:
                break
            if WINDOWED:
                advance_tail(n, par, hist)
            for s in range(ns):
                ypos[:] = pos
                yvel[:] = vel
                for j in range(s):
                    if rk_a[s, j] != 0.0:
                        ypos += (h * rk_a[s, j]) * stages[j, :, 0:3]
                        yvel += (h * rk_a[s, j]) * stages[j, :, 3:6]
                evaluate(n, rk_c[s] * h, s, ypos, yvel, mass, pairs, par, hist, fits, work,
                         Z, rhs_copy, acc, G, w)
                stages[s, :, 0:3] = yvel
                stages[s, :, 3:6] = acc
                if s == 0 and HIST:
                    push_history(n, par, hist, fits, pos, G, w)
            for s in range(ns):
                pos += (h * rk_b[s]) * stages[s, :, 0:3]
                vel += (h * rk_b[s]) * stages[s, :, 3:6]
        return 0, n_steps, 0.0

    return run
