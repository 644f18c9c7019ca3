"""The named structures the bead kernels take (no numba here; built by :mod:`swimhpc.beads.run`).

Which effects exist is told by the *types* of these structures, never by numbers: an effect
that is off is ``None``, and a kernel that receives an optional part as an argument starts
with ``if part is None:`` -- numba compiles one specialisation per combination of types and
removes the branches that cannot be taken (docs/beads.md, "How kernels are compiled and
cached"). Every physical number is a field, so a parameter sweep never recompiles.

Arrays are the declared buffers of :mod:`swimhpc.beads.declare` (allocated by
:func:`swimhpc.effects.allocate`) or parameters computed from the scene (masses, bonds,
fitted history coefficients, the Butcher tableau). Buffer names are given in brackets.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

Array = np.ndarray
Optional = Any        # None (effect off) or the structure named in the field's comment


class Shaking(NamedTuple):
    """u0(t) = U [sin wt + eps cos 2wt] (eq. flow)."""

    amplitude: float
    omega: float
    eps: float


class Gravity(NamedTuple):
    """Weight and buoyancy -(m_i - m_f) g e_y."""

    m_f: float
    g: float


class Springs(NamedTuple):
    """V = c (|r_i - r_j| - b)^2 per bond; a bond longer than max_length is 'stretch'."""

    pairs: Array          # (bonds, 2) int64
    c: float
    b: float
    max_length: float


class Bending(NamedTuple):
    """V_bend of the ring (eq. fp_bend)."""

    kappa: float


class Potentials(NamedTuple):
    """F^(P): each None when off."""

    gravity: Optional     # Gravity
    springs: Optional     # Springs
    bending: Optional     # Bending


class Model(NamedTuple):
    """What every run has: masses, the step, the shaking and the pointwise terms."""

    mass: Array           # (n,)
    dt: float
    t0: float
    n_steps: int          # the end of the run: the last check and sample are at step n_steps
    shaking: Shaking
    potentials: Potentials
    fluid_acceleration: Optional   # float m_f: F^(0) = m_f du0/dt
    added_mass: Optional           # float m_f / 2
    stokes_drag: Optional          # float zeta = 6 pi eta a
    min_distance: float            # 'overlap' below this bead distance
    energy_tolerance: float        # 'energy' above this kinetic energy (inf: no check)


class State(NamedTuple):
    """The beads and the integrator's scratch. Only positions and velocities carry state
    from one step to the next; the rest is overwritten before it is read in every step."""

    positions: Array         # (n, 3) [positions]
    velocities: Array        # (n, 3) [velocities]
    stages: Array            # (stages, n, 6) [stages]: RK slopes (velocity, acceleration)
    stage_positions: Array   # (n, 3) [stage_positions]
    stage_velocities: Array  # (n, 3) [stage_velocities]
    accelerations: Array     # (n, 3) [accelerations]
    forces: Array            # (n, 3) [fluid_forces]: G_i = F_i^(1) of the stage solve
    potential: Array         # (n, 3) [forces]: F^(P)
    rhs: Array               # (3n,) [rhs]


class Tableau(NamedTuple):
    """Butcher tableau of the explicit integrator."""

    a: Array
    b: Array
    c: Array


class Oseen(NamedTuple):
    eta: float


class RPY(NamedTuple):
    eta: float
    radius: float


class NewestInterval(NamedTuple):
    """(1/rho_f) int_0^h H(r, s) ds of the dynamic Oseen tensor: the implicit coupling."""

    dt: float
    nu: float
    rho_f: float


class Mobility(NamedTuple):
    """The check that the steady Oseen grand mobility 1/zeta + O stays positive definite."""

    eta: float
    zeta: float


class Hydro(NamedTuple):
    """Hydrodynamic interaction: exactly one of oseen, rpy, dynamic is set."""

    oseen: Optional       # Oseen
    rpy: Optional         # RPY
    dynamic: Optional     # NewestInterval
    mobility: Optional    # Mobility (oseen and dynamic-oseen)
    matrix: Array         # (3n, 3n) [hydro_matrix]: M_ij
    system: Array         # (3n, 3n) [hydro_system]
    rhs_copy: Array       # (3n,) [rhs_copy]: right-hand side kept for the fallback solve


class BassetExponential(NamedTuple):
    accumulators: Array   # (K, n, 3) [basset_history]
    weights: Array        # (stages + 1, K, 2): history.stage_weights


class Basset(NamedTuple):
    c_b: float            # 6 pi eta a^2 / sqrt(pi nu)
    implicit: float       # 2 c_B sqrt(h): the newest interval, on the left-hand side
    slip_jump: bool       # keep the w0 / sqrt(t) term of an initial slip
    samples: Array        # slip samples: (L, n, 3) [basset_history] or the two newest
                          # (2, n, 3) [basset_samples] (exponential scheme)
    initial_slip: Array   # (n, 3) [initial_slip]
    slip: Array           # (n, 3) [slip]: w_i of the current stage
    integral: Array       # (n, 3) [basset_integral]: I_i of the current stage
    exponential: Optional  # BassetExponential
    graded: Optional      # GradedBasset


class OseenExponential(NamedTuple):
    accumulators: Array   # (K, n, 3) [oseen_history]
    weights: Array        # (stages + 1, K, 2): history.stage_weights
    cp: Array             # (R, K) fitted coefficients of p on a log-r table
    cq: Array             # (R, K) and of q
    r_ln0: float
    r_dln: float
    stage_sums: Array     # (n, 3, K) [oseen_stage_sums]: accumulators at the stage time


class Retarded(NamedTuple):
    """The separation r_i(t) - r_j(t') of the past force (lab frame, or co-moving with the
    shaken liquid when comoving is the Shaking). The past positions are stored as *frame
    positions* xi_j = x_j - X0 e_y in the co-moving frame (x_j in the lab), so that beads at
    rest (lab) or carried by the liquid (co-moving) have xi_j(t') = xi_j(t) exactly and the
    retarded sum equals the current one to round-off."""

    positions: Array      # (L, n, 3) [position_history]: frame positions
    comoving: Optional    # Shaking


class DynamicOseen(NamedTuple):
    """The memory of the dynamic Oseen disturbance (lags >= h)."""

    nu: float
    rho_f: float
    samples: Array        # force samples (L, n, 3) [oseen_history] or (2, n, 3) [oseen_samples]
    disturbance: Array    # (n, 3) [disturbance]: d_i^hist
    retarded: Optional    # Retarded
    exponential: Optional  # OseenExponential
    graded: Optional      # GradedOseen


class Window(NamedTuple):
    """The 'window' scheme: the last ``steps`` intervals exactly, older ones by the mean of
    the signal over the ``period_steps`` before the window."""

    steps: int
    period_steps: int
    tail: Array           # (3, n, 3) [tail_mean]: count, summed slip, summed force


class Effects(NamedTuple):
    """The parts of a run that exist only when their effect is on."""

    hydro: Optional       # Hydro
    basset: Optional      # Basset
    oseen: Optional       # DynamicOseen
    window: Optional      # Window


class Record(NamedTuple):
    """The samples of a run, every ``every`` steps."""

    every: int
    time: Array           # (samples,) [record_time]
    y_c: Array            # (samples,) [record_y_c]
    positions: Optional   # (samples, n, 3) [record_positions], when needed


# --- the graded history (numerics.history = "graded", issue 12; swimhpc.beads.graded_history) ---

class Layout(NamedTuple):
    """The shape of the graded cover (counts in intervals of length h = dt;
    :func:`swimhpc.beads.graded_blocks.make_layout`)."""

    fine: int             # newest intervals summed one by one
    per_level: int        # blocks per level below the cap
    cap_level: int        # longest blocks: 2**cap_level intervals
    window: int           # intervals of the window (> the run: no window)
    period: int           # intervals of one period (tail mean, centre of the far zone)
    far: int              # lag (intervals) where the far zone starts; 0: no far zone
    ring: int             # ring length of the levels below the cap
    cap_ring: int         # ring length of the cap level
    samples: int          # ring length of the raw samples


class FarOseen(NamedTuple):
    """The far zone of the dynamic Oseen sum (Markovian, second-order Taylor in delta)."""

    decay: Array          # (K,) e^{-lambda h}
    weight: Array         # (K,) (1 - e^{-lambda h}) / lambda
    rates: Array          # (K,) lambda
    start: float          # S0: the lag of the fits' origin (exponentials e^{-lambda (s - S0)})
    coef: Array           # (U, 6, K): p, p_u, p_uu, F, F_u, F_uu on a uniform grid in u = r^2
    du: float             # grid step in u
    sums: Array           # (K, n, 30) [oseen_far_sums]: the intervals in the far zone and the
                          # window (those that entered, less those that left the window)
    leave: Array          # (K,) the weights of the interval leaving the window (lag W h)
    centre: Array         # (n, 3) [oseen_far_centre]: sum of the frame positions of the last period
    moments: Array        # (n, 30, K) [oseen_far_moments] scratch: recentred moments
    centres: Array        # (n, 3) [oseen_far_centres] scratch: the expansion points
    work: Array           # (64 + K,) [oseen_far_work] scratch (from 64: the K weights of a push, the
                          # K factors of a sum)
    cf: Array             # (6, K) [oseen_far_cf] scratch: coefficients at the pair's u
    m0: Array             # (2, 3) [oseen_far_m0] scratch
    m1: Array             # (3, 3, 3) [oseen_far_m1] scratch
    s2: Array             # (5, 6, 3) [oseen_far_s2] scratch


class GradedOseen(NamedTuple):
    """Graded history of the dynamic Oseen sum (the forces are DynamicOseen.samples)."""

    layout: Layout
    table: Array          # kernel_tables.tables()
    frame: Array          # (L, n, 3) [oseen_frame]: raw frame positions xi
    blocks: Array         # (cap + 1, ring, n, 4, 3) [oseen_blocks]
    past: Array           # (3, n, 3) [oseen_past]: d^hist at the last three evaluations
    past_t: Array         # (3,) [oseen_past_t]: their times (from the run's start)
    pieces: Array         # (P, 4) int64 [oseen_pieces] scratch: the cover (graded_blocks.cover)
    nodes: Array          # (23, M) [oseen_nodes] scratch: one bead's quadrature nodes, work
    here: Array           # (n, 3) [oseen_here] scratch: the frame positions of the targets
    scratch: Array        # (16,) [oseen_scratch] scratch
    every: int            # evaluate the sum every this many steps (>= 1)
    current: bool         # the separation 'current' (xi_j(t) at every lag)
    comoving: Optional    # Shaking of the co-moving frame, or None (lab frame)
    every_stage: bool     # evaluate at every stage (tests of the extrapolation)
    far: Optional         # FarOseen or None


class FarBasset(NamedTuple):
    decay: Array          # (K,) e^{-lambda h}
    weight: Array         # (K,) c_k (1 - e^{-lambda h}) / lambda
    rates: Array          # (K,) lambda
    start: float          # S0
    sums: Array           # (K, n, 3) [basset_far_sums]: as FarOseen.sums
    leave: Array          # (K,) the weights of the interval leaving the window (lag W h)
    factors: Array        # (2, K + 1) [basset_far_factors] scratch: e^{-lambda tau} of the
                          # last two stage offsets tau, tau + 1 in column K (0: empty)


class GradedBasset(NamedTuple):
    layout: Layout
    blocks: Array         # (cap + 1, ring, n, 2, 3) [basset_blocks]
    offsets: Array        # (S,) the distinct stage offsets tau of the integrator (c h)
    stage_index: Array    # (stages,) int64: the offset of each Runge-Kutta stage
    stage_sums: Array     # (MAX_OFFSETS, n, 3) [basset_stage_sums] scratch: the sum at each
                          # offset (graded_layout.MAX_OFFSETS)
    pieces: Array         # (P, 4) int64 [basset_pieces] scratch: the cover
    nodes: Array          # (7, 2P) [basset_nodes] scratch: lag, weight, offset of the block
                          # nodes, then their weights at each offset
    index: Array          # (2P, 2) int64 [basset_index] scratch: level and ring slot of each node
    one_offset: Array     # (1,) [basset_one_offset] scratch: the offset of basset_sum
    far: Optional         # FarBasset or None
    every_stage: bool     # evaluate at every stage (tests of the stage sums)
