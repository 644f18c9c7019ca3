"""Compiled stepper of the bead model: :func:`run` integrates steps [n0, n1) of one run.

Module-level kernels (:func:`swimhpc.compiled.njit`). Which effects exist is told by the
argument types (:mod:`swimhpc.beads.arguments`): an effect that is off is None, and numba
compiles one specialisation of :func:`run` per combination of types with the branches of the
off effects removed; every physical number is a field of the arguments, so a parameter sweep
never recompiles. The memory terms (Basset, dynamic Oseen history) are in
:mod:`swimhpc.beads.memory`.

Equations per bead i (section 2.2 and appendix A of the paper), slip w_i = v_i - u_i:

    m_i dv_i/dt = F_i^(0) + F_i^(1) + F_i^(P)                                   (eq. newton)
    F_i^(0) = m_f du0/dt                                                          (eq. fd0)
    F_i^(1) = -(m_f/2) (dv_i/dt - du0/dt) - zeta w_i - c_B [2 sqrt(h) (dv_i/dt - du0/dt)
              + int_0^{t-h} w_i'(tau) / sqrt(t - tau) dtau (+ w_i(0)/sqrt(t))]      (eq. fd1)
    u_i = u0 + d_i,  d_i = -sum_{j != i} M_ij F_j^(1) - (history part)           (eq. ui)

with c_B = 6 pi eta a^2 / sqrt(pi nu), M_ij the steady Oseen or RPY tensor, or for the dynamic
Oseen tensor (1/rho_f) int_0^h H(r_ij, s) ds (newest interval, implicit) plus the convolution
over older lags (:mod:`swimhpc.beads.memory`, fits in :mod:`swimhpc.beads.history`). The instantaneous (implicitly solved)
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

import math

from swimhpc.beads import memory, terms
from swimhpc.compiled import njit
from swimhpc.physics import dynamic_oseen, oseen_tensor, shaking

#: status codes of a run, and the check each names
CHECKS = ("ok", "nan", "overlap", "stretch", "mobility", "energy")


# --- linear algebra of the stage solve -------------------------------------------------------

@njit(borrowing=True)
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


@njit(borrowing=True)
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


@njit(borrowing=True)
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


@njit(borrowing=True)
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


# --- pointwise terms: each optional part is an argument, None when off ------------------------

@njit(borrowing=True)
def or_zero(value):
    """A coefficient of an optional term: 0 when the term is off (None)."""
    if value is None:
        return 0.0
    return value


@njit(borrowing=True)
def _gravity(pos, mass, gravity, out):
    if gravity is None:
        return
    terms.weight(pos, mass, gravity.m_f, gravity.g, out)


@njit(borrowing=True)
def _springs(pos, springs, out):
    if springs is None:
        return
    terms.spring(pos, springs.pairs, springs.c, springs.b, out)


@njit(borrowing=True)
def _bending(pos, bending, out):
    if bending is None:
        return
    terms.bending(pos, bending.kappa, out)


@njit(borrowing=True)
def potential_forces(pos, mass, potentials, out):
    """out = F^(P): weight and buoyancy, springs, bending (those that are on)."""
    out[:] = 0.0
    _gravity(pos, mass, potentials.gravity, out)
    _springs(pos, potentials.springs, out)
    _bending(pos, potentials.bending, out)


@njit(borrowing=True)
def _fluid_force(m_f, du0):
    """F^(0) = m_f du0/dt, 0 when off."""
    if m_f is None:
        return 0.0
    return m_f * du0


@njit(inline="always")
def _add_tensor_block(M, i, j, a, c, rx, ry, rz, scale):
    """M[3i:3i+3, 3j:3j+3] += scale (a 1 + c r_hat r_hat)."""
    rh = (rx, ry, rz)
    for p in range(3):
        for q in range(3):
            v = c * rh[p] * rh[q]
            if p == q:
                v += a
            M[3 * i + p, 3 * j + q] += scale * v


@njit(borrowing=True)
def pair_tensor(r, oseen, rpy, dynamic):
    """(a, c) of the coupling tensor a 1 + c r_hat r_hat (exactly one kind is not None)."""
    # numba removes the branch of an argument that is None, but compiles both branches of
    # one that is not: every use of an optional part is guarded by a test of that part
    a = 0.0
    c = 0.0
    if oseen is not None:
        a, c = oseen_tensor.oseen(r, oseen.eta)
    if rpy is not None:
        a, c = oseen_tensor.rpy(r, rpy.eta, rpy.radius)
    if dynamic is not None:
        P, Q = dynamic_oseen.integral(r, dynamic.dt, dynamic.nu)
        a = P / dynamic.rho_f
        c = -Q / dynamic.rho_f
    return a, c


@njit(borrowing=True)
def coupling(pos, hydro):
    """hydro.matrix = M_ij: the part of the disturbance that is solved for implicitly."""
    M = hydro.matrix
    nb = pos.shape[0]
    M[:] = 0.0
    for i in range(nb):
        for j in range(i + 1, nb):               # the tensors are even in r
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            rz = pos[i, 2] - pos[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            a, c = pair_tensor(r, hydro.oseen, hydro.rpy, hydro.dynamic)
            _add_tensor_block(M, i, j, a, c, rx / r, ry / r, rz / r, 1.0)
            _add_tensor_block(M, j, i, a, c, rx / r, ry / r, rz / r, 1.0)


@njit(borrowing=True)
def solve_forces(pos, mass, zeta, implicit_mass, hydro, rhs, G):
    """G = the forces F^(1) of the stage: the 3N x 3N implicit solve with hydrodynamic
    interaction, a diagonal one without."""
    nb = pos.shape[0]
    if hydro is None:
        for i in range(nb):
            diag = 1.0 + implicit_mass / mass[i]
            for d in range(3):
                G[i, d] = rhs[3 * i + d] / diag
        return
    # the system D + zeta M is symmetric (M_ij = M_ji, the tensors are even in r) and
    # positive definite in every stable run: Cholesky, Gaussian elimination otherwise
    M2 = hydro.system
    rhs_copy = hydro.rhs_copy
    coupling(pos, hydro)
    stage_matrix(hydro.matrix, zeta, implicit_mass, mass, M2)
    for p in range(3 * nb):
        rhs_copy[p] = rhs[p]
    if not cholesky_solve_in_place(M2, rhs):
        for p in range(3 * nb):
            rhs[p] = rhs_copy[p]
        stage_matrix(hydro.matrix, zeta, implicit_mass, mass, M2)
        solve_in_place(M2, rhs)
    for i in range(nb):
        for d in range(3):
            G[i, d] = rhs[3 * i + d]


# --- checks and records ------------------------------------------------------------------------

@njit(borrowing=True)
def kinetic(vel, mass, added_mass):
    mu = or_zero(added_mass)
    e = 0.0
    for i in range(vel.shape[0]):
        e += 0.5 * (mass[i] + mu) * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
    return e


@njit(borrowing=True)
def _longest_bond(pos, springs):
    """(3, length) for a spring longer than max_length, else (0, 0)."""
    if springs is None:
        return 0, 0.0
    pairs = springs.pairs
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        r = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                      + (pos[i, 2] - pos[j, 2]) ** 2)
        if r > springs.max_length:
            return 3, r
    return 0, 0.0


@njit(borrowing=True)
def _mobility_positive(pos, mobility, M):
    """The grand mobility 1/zeta + steady Oseen stays positive definite (appendix A)."""
    if mobility is None:
        return True
    nb = pos.shape[0]
    M[:] = 0.0
    for i in range(nb):
        for j in range(nb):
            if i == j:
                continue
            rx = pos[i, 0] - pos[j, 0]
            ry = pos[i, 1] - pos[j, 1]
            rz = pos[i, 2] - pos[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            a, c = oseen_tensor.oseen(r, mobility.eta)
            _add_tensor_block(M, i, j, a * mobility.zeta, c * mobility.zeta, rx / r, ry / r,
                              rz / r, 1.0)
    for k in range(3 * nb):
        M[k, k] += 1.0
    return cholesky_factor_in_place(M)  # Cholesky test


@njit(inline="always")
def checks(pos, vel, model, hydro):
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
            if r < model.min_distance:
                return 2, r
    code, r = _longest_bond(pos, model.potentials.springs)
    if code != 0:
        return code, r
    if hydro is not None:
        if not _mobility_positive(pos, hydro.mobility, hydro.matrix):
            return 4, 0.0
    return 0, 0.0


@njit(borrowing=True)
def _record_positions(positions, k, pos):
    if positions is None:
        return
    for i in range(pos.shape[0]):
        for d in range(3):
            positions[k, i, d] = pos[i, d]


@njit(borrowing=True)
def record_sample(record, k, t, pos, mass, mtot):
    """Sample k: time, centre-of-mass height y_c (and positions, when recorded)."""
    yc = 0.0
    for i in range(pos.shape[0]):
        yc += mass[i] * pos[i, 1]
    record.time[k] = t
    record.y_c[k] = yc / mtot
    _record_positions(record.positions, k, pos)


# --- the stepper -------------------------------------------------------------------------------
#
# Cost of passing structures: numba counts references to every array a function binds (an
# atomic increment and decrement per array, for each argument of a call and each parameter of
# an inlined function), so handing a structure of 20 arrays down a chain of calls four times
# per step costs more than the arithmetic of a small run. The stepper is therefore one
# compiled function, _run, that binds the structures once per segment and holds the step and
# stage loops itself; what it calls per stage takes only the part it works on (the memory
# terms, inlined at numba's level so that their None tests stay resolved, and the stage
# solve and Markovian sums, compiled functions of their arrays). An inlined function keeps
# the None-pruning only where the optional part is an argument of the function it is inlined
# into: _run therefore takes the parts of Effects as arguments.

@njit(borrowing=True)
def _run(state, model, rk, hydro, basset, oseen, window, record, n0, n1):
    """:func:`run` with the parts of Effects as arguments."""
    pos = state.positions
    vel = state.velocities
    stages = state.stages
    ypos = state.stage_positions
    yvel = state.stage_velocities
    acc = state.accelerations
    G = state.forces
    FP = state.potential
    rhs = state.rhs
    mass = model.mass
    potentials = model.potentials
    sh = model.shaking
    t0 = model.t0
    h = model.dt
    rk_a = rk.a
    rk_b = rk.b
    rk_c = rk.c
    ns = rk_b.shape[0]
    nb = pos.shape[0]
    # the coefficients of the optional pointwise terms (0 when off)
    mu = or_zero(model.added_mass)
    zeta = or_zero(model.stokes_drag)
    kappa = 0.0
    # arrays of the optional parts, bound once (an array taken from a structure inside a loop
    # costs a reference count per use) and used only under the same test
    if basset is not None:
        kappa = basset.implicit
        c_b = basset.c_b
        Ib = basset.integral
        w = basset.slip
    if oseen is not None:
        dh = oseen.disturbance
    mtot = 0.0
    for i in range(nb):
        mtot += mass[i]
    every = record.every
    times = record.time
    k = (n0 + every - 1) // every
    last = n1 if n1 < model.n_steps else model.n_steps + 1
    for n in range(n0, last):
        code, value = checks(pos, vel, model, hydro)
        if code != 0:
            return code, n, value
        if model.energy_tolerance < math.inf:
            ke = kinetic(vel, mass, model.added_mass)
            if ke > model.energy_tolerance:
                return 5, n, ke
        if n % every == 0 and k < times.shape[0]:
            record_sample(record, k, t0 + n * h, pos, mass, mtot)
            k += 1
        if n == model.n_steps:
            break
        # one explicit Runge-Kutta step t_n -> t_n+1 (the history is stored at stage 0)
        memory.advance_tail(n, window, basset, oseen)
        for s in range(ns):
            # stage state: y = y_n + h sum_{j<s} a_sj k_j
            for i in range(nb):
                for d in range(3):
                    ypos[i, d] = pos[i, d]
                    yvel[i, d] = vel[i, d]
            for j in range(s):
                if rk_a[s, j] != 0.0:
                    c = h * rk_a[s, j]
                    for i in range(nb):
                        for d in range(3):
                            ypos[i, d] += c * stages[j, i, d]
                            yvel[i, d] += c * stages[j, i, 3 + d]
            # forces F^(1) and accelerations at t = t_n + tau of the stage state
            tau = rk_c[s] * h
            t = t0 + n * h + tau
            u0 = shaking.velocity(t, sh.amplitude, sh.omega, sh.eps)
            du0 = shaking.acceleration(t, sh.amplitude, sh.omega, sh.eps)
            f0 = _fluid_force(model.fluid_acceleration, du0)
            potential_forces(ypos, mass, potentials, FP)
            if basset is not None:
                memory.basset_integral(n, tau, h, s, basset, window)
            if oseen is not None:
                memory.oseen_disturbance(n, tau, t0, h, s, ypos, oseen, window)
            for i in range(nb):
                for d in range(3):
                    fo = f0 if d == 1 else 0.0
                    dd = du0 if d == 1 else 0.0
                    uu = u0 if d == 1 else 0.0          # u0 + history part of the disturbance
                    if oseen is not None:
                        uu += dh[i, d]
                    val = (-(mu + kappa) * ((fo + FP[i, d]) / mass[i] - dd)
                           - zeta * (yvel[i, d] - uu))
                    if basset is not None:
                        val -= c_b * Ib[i, d]
                    rhs[3 * i + d] = val
            solve_forces(ypos, mass, zeta, mu + kappa, hydro, rhs, G)
            for i in range(nb):
                for d in range(3):
                    fo = f0 if d == 1 else 0.0
                    acc[i, d] = (fo + G[i, d] + FP[i, d]) / mass[i]
                    stages[s, i, d] = yvel[i, d]
                    stages[s, i, 3 + d] = acc[i, d]
            if basset is not None:
                # slip seen by the Basset memory: relative to u0 + the history part of the
                # disturbance (its instantaneous part is quasi-steady, like du_i/dt ~ du0/dt)
                for i in range(nb):
                    for d in range(3):
                        u = u0 if d == 1 else 0.0
                        if oseen is not None:
                            u += dh[i, d]
                        w[i, d] = yvel[i, d] - u
            if s == 0:
                memory.push_basset(n, h, basset)
                memory.push_oseen(n, h, t0, pos, G, oseen)
        for s in range(ns):
            c = h * rk_b[s]
            for i in range(nb):
                for d in range(3):
                    pos[i, d] += c * stages[s, i, d]
                    vel[i, d] += c * stages[s, i, 3 + d]
    return 0, min(n1, model.n_steps), 0.0


@njit(borrowing=True)
def run(state, model, rk, effects, record, n0, n1):
    """Integrate steps [n0, n1) from the state at step n0: at every step n the checks, the
    sample (every ``record.every`` steps), then the step to n + 1; at n1 = model.n_steps also
    the checks and sample of the last step. Returns (status, step, value), status 0 if fine.

    Per step (eq. newton, fd0, fd1 of the module docstring, stage by stage of the explicit
    Runge-Kutta tableau rk): F^(P) and F^(0) at the stage state, the memory terms (Basset
    I_i, dynamic Oseen d_i^hist), the right-hand side of the stage system, the forces G_i =
    F_i^(1) (solve_forces), the accelerations; at stage 0 the samples of t_n join the history.

    All that carries over from one step to the next is in the arguments' buffers (positions,
    velocities, the history samples, accumulators, tail, initial slip, records), so a run
    split at any step boundary, [0, m) then [m, n_steps), is bit-identical to one call."""
    return _run(state, model, rk, effects.hydro, effects.basset, effects.oseen, effects.window,
                record, n0, n1)
