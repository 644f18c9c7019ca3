"""The time loop of the lattice Boltzmann solver, its state and its coupling hooks.

The loop is Python; each step calls one jitted kernel per part:

    for each coupling: before_step(state, n)   # boundary pre-passes (walls, spheres), IBM
                                               # force spreading into state.force_field
    fused_step(...)                            # stream + collide, force F_n of the drive
    state.step = n
    for each coupling: after_step(state, n)    # particle dynamics, sampling, interpolation
    every check_every steps: the fluid checks (NaN, Mach, density), then coupling.check

Step n takes the post-collision populations of time n - 1 to those of time n (lattice
units, dt = 1). All run state lives in the declared buffers (``state.buffers``, allocated by
:func:`swimhpc.effects.allocate`) plus ``state.step``; which population buffer is current
follows from the parity of the step. So a run stopped after any step continues bit for bit
from :meth:`FluidState.snapshot` (tests/unit/test_lbm_stepper.py); the checkpoint files of
issue 13 store exactly that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from swimhpc.effects import AssembledModel, allocate
from swimhpc.lbm import collision, layout as lay, stream
from swimhpc.lbm.forcing import Drive
from swimhpc.lbm.lattice import CS2, C, Q, W
from swimhpc.lbm.walls import WALL_AXES, grid_shape, wall_link_count
from swimhpc.results import UnstableRun


#: the two population buffers (A/B); the current one is POPULATIONS[step % 2]
POPULATIONS = ("populations_a", "populations_b")


@dataclass
class FluidState:
    """The fluid's buffers and step counter, and views of them.

    * ``planes``: the aligned population planes of buffers ``populations_a`` and ``_b``;
      the current post-collision populations are ``planes[step % 2]``, as the logical view
      :attr:`f` ``[q, x, y, z]`` (shifted populations h = f - w, see
      :mod:`swimhpc.lbm.lattice`).
    * ``solid``: the (nx, ny, nz) uint8 mask (walls and particle nodes) or None;
    * ``force_field``: the (nx, ny, nz, 3) force density added to the drive, or None;
    * ``rho``, ``u``: the (nx, ny, nz) and (nx, ny, nz, 3) macroscopic output of the last
      step (u with the half-force correction), or None.
    """

    layout: lay.Layout
    grid: stream.Grid
    buffers: dict[str, np.ndarray]
    step: int = 0
    planes: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __post_init__(self):
        self.planes = tuple(lay.planes(self.buffers[n], self.layout) for n in POPULATIONS)

    def _view(self, name: str, shape) -> np.ndarray | None:
        arr = self.buffers.get(name)
        return None if arr is None else arr.reshape(shape)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.layout.shape

    @property
    def solid(self) -> np.ndarray | None:
        return self._view("solid", self.shape)

    @property
    def force_field(self) -> np.ndarray | None:
        return self._view("force_field", self.shape + (3,))

    @property
    def rho(self) -> np.ndarray | None:
        return self._view("rho", self.shape)

    @property
    def u(self) -> np.ndarray | None:
        return self._view("velocity", self.shape + (3,))

    @property
    def current(self) -> np.ndarray:
        return self.planes[self.step % 2]

    @property
    def following(self) -> np.ndarray:
        return self.planes[(self.step + 1) % 2]

    @property
    def f(self) -> np.ndarray:
        """Current post-collision shifted populations h[q, x, y, z] (a strided view)."""
        return lay.view(self.current, self.layout)

    def populations(self) -> np.ndarray:
        """Current post-collision populations f = h + w (a float64 copy, for tests)."""
        return self.f.astype(np.float64) + W.reshape(Q, 1, 1, 1)

    def snapshot(self) -> tuple[dict[str, np.ndarray], int]:
        """Copies of every buffer and the step: all the state a continuation needs. The
        population buffers are given as their aligned planes (the alignment slack of the
        declared buffer depends on its address and is not state)."""
        out = {k: v.copy() for k, v in self.buffers.items() if k not in POPULATIONS}
        for name, p in zip(POPULATIONS, self.planes):
            out[name] = p.copy()
        return out, self.step

    def restore(self, buffers: dict[str, np.ndarray], step: int) -> None:
        """Load a :meth:`snapshot` into this state's (already allocated) buffers."""
        if set(buffers) != set(self.buffers):
            raise ValueError(f"snapshot buffers {sorted(buffers)} differ from the state's "
                             f"{sorted(self.buffers)}")
        for k, v in buffers.items():
            target = self.planes[POPULATIONS.index(k)] if k in POPULATIONS else self.buffers[k]
            if target.shape != v.shape or target.dtype != v.dtype:
                raise ValueError(f"snapshot buffer {k!r}: {v.dtype}{v.shape} does not fit "
                                 f"{target.dtype}{target.shape}")
            target[...] = v
        self.step = int(step)


def _grid(layout: lay.Layout, wall_axes: tuple[int, ...]) -> stream.Grid:
    """The kernel's grid: the computed box leaves out the wall layers (x, z only: y is the
    periodic shaking direction)."""
    if 1 in wall_axes:
        raise ValueError("walls close x and z only; y is periodic")
    nx, _, nz = layout.shape
    x0, x1 = (1, nx - 1) if 0 in wall_axes else (0, nx)
    z0, z1 = (1, nz - 1) if 2 in wall_axes else (0, nz)
    return stream.Grid(layout.nx, layout.ny, layout.nz, layout.pitch, x0, x1, z0, z1)


def new_state(scene, model: AssembledModel) -> FluidState:
    """Allocate the declared buffers of a scene's model and build the state (step 0, all
    populations zero: the fluid at rest with density 1)."""
    from swimhpc.lbm.declare import precision

    walls = bool(scene.effects["walls"])
    layout = lay.make_layout(grid_shape(scene.numerics["box_cells"], walls), precision(scene))
    return FluidState(layout, _grid(layout, WALL_AXES if walls else ()), allocate(model))


def raw_state(shape: tuple[int, int, int], dtype: str = "float64",
              wall_axes: tuple[int, ...] = ()) -> FluidState:
    """A state of any grid with walls on any of the axes x, z, its buffers allocated here
    (for tests and benchmarks; a scene's run allocates through :func:`new_state`)."""
    layout = lay.make_layout(shape, dtype)
    n = lay.buffer_length(layout)
    buffers = {"populations_a": np.zeros(n, dtype), "populations_b": np.zeros(n, dtype)}
    if wall_axes:
        links = wall_link_count(shape, wall_axes)
        buffers.update(solid=np.zeros(shape, np.uint8),
                       wall_links=np.zeros((4, links), np.int64),
                       wall_force=np.zeros((4, 3)))
    return FluidState(layout, _grid(layout, wall_axes), buffers)


def set_equilibrium(state: FluidState, rho: float, u: Sequence[float],
                    where: np.ndarray | None = None) -> None:
    """Set the current populations to the equilibrium of (rho, u) (everywhere, or at the
    nodes of the boolean mask ``where``)."""
    u = np.asarray(u, dtype=float)
    cu = C.astype(float) @ u
    heq = W * (rho - 1.0 + rho * (cu / CS2 + 0.5 * cu * cu / CS2**2 - 0.5 * (u @ u) / CS2))
    f = state.f
    for q in range(Q):
        if where is None:
            f[q] = heq[q]
        else:
            f[q][where] = heq[q]


# ---------------------------------------------------------------------------------------
# couplings


class Coupling:
    """What an effect or a particle adds to the loop. Override the hooks you need.

    * ``start(stepper)``: once, when the stepper is built (at step 0 of a new run): keep the
      stepper (its ``stats``, ``force``), record the initial state;
    * ``before_step(state, n)``: before the fused step n (streaming from n - 1 to n, boundary
      time n - 1/2): write ghost populations (:func:`swimhpc.lbm.boundary.bounce_back`),
      spread forces into ``state.force_field``;
    * ``after_step(state, n)``: the populations are those of time n: move particles, sample;
    * ``check(state, n)``: raise :class:`~swimhpc.results.UnstableRun` (every
      ``numerics.check_every`` steps, after the fluid checks);
    * ``results(state)``: (scalars, series, protocol) of the run for the Outcome.
    """

    name = "coupling"

    def start(self, stepper: "Stepper") -> None:
        pass

    def before_step(self, state: FluidState, n: int) -> None:
        pass

    def after_step(self, state: FluidState, n: int) -> None:
        pass

    def check(self, state: FluidState, n: int) -> None:
        pass

    def results(self, state: FluidState) -> tuple[dict, dict, dict]:
        return {}, {}, {}


@dataclass(frozen=True)
class Limits:
    """The fluid checks (``numerics`` keys max_mach, max_density_drift, check_every)."""

    max_mach: float = 0.3
    max_density_drift: float = 0.05
    check_every: int = 100


@dataclass
class Stepper:
    """Advance a :class:`FluidState` with a collision, the drive and the couplings."""

    state: FluidState
    par: Any
    drive: Drive
    couplings: Sequence[Coupling] = ()
    limits: Limits = Limits()
    time_unit: float = 1.0          # model time of one step (for diagnostics)
    on_step: Callable[[int], None] | None = None

    def __post_init__(self):
        field = self.state.force_field
        self._field = None if field is None else field.reshape(-1)
        rho, u = self.state.rho, self.state.u
        self._macro = None if rho is None else (rho.reshape(-1), u.reshape(-1))
        solid = self.state.solid
        self._solid = None if solid is None else solid.reshape(-1)
        self._stats = np.zeros((self.state.grid.nx, stream.NSTAT))
        self._step = stream.step_kernel(self.state.grid)

    def force(self, n: int) -> tuple[float, float, float]:
        return (0.0, self.drive.force(n), 0.0)

    def _kernel_force(self, n: int):
        """The drive argument of the fused step: None without body force and field."""
        if self._field is None and not getattr(self.drive, "body_force", True):
            return None
        return self.force(n)

    def advance(self, until: int) -> None:
        """Take steps until ``state.step == until``; check every ``check_every`` steps and
        at the last one."""
        st = self.state
        every = self.limits.check_every
        while st.step < until:
            n = self.step()
            if n % every == 0 or n == until:
                self.check(n)

    def step(self) -> int:
        """One step n = state.step + 1 without the checks (the couplings before it, the
        fused step, the couplings after it); returns n. :meth:`advance` is the way to run:
        it checks."""
        st = self.state
        n = st.step + 1
        for c in self.couplings:
            c.before_step(st, n)
        self._step(st.current, st.following, st.grid, self.par, self._kernel_force(n),
                   self._field, self._macro)
        st.step = n
        for c in self.couplings:
            c.after_step(st, n)
        return n

    def stats(self, u_ref: float = 0.0) -> dict[str, float]:
        """Fluid statistics of the current populations (fluid nodes only)."""
        st = self.state
        stream.plane_stats(st.current, st.grid, self._solid, self.force(st.step), self._field,
                           u_ref, self._stats)
        s = self._stats
        nodes = float(s[:, stream.STAT_NODES].sum())
        mass = float(s[:, stream.STAT_MASS].sum())
        return {
            "nodes": nodes, "mass": mass,
            "momentum": tuple(float(s[:, k].sum()) for k in
                              (stream.STAT_JX, stream.STAT_JY, stream.STAT_JZ)),
            "rho_min": float(s[:, stream.STAT_RHO_MIN].min()),
            "rho_max": float(s[:, stream.STAT_RHO_MAX].max()),
            "u_max": math.sqrt(float(s[:, stream.STAT_U2_MAX].max())),
            "u_dev_max": math.sqrt(float(s[:, stream.STAT_DEV2_MAX].max())),
            "nonfinite": int(s[:, stream.STAT_NONFINITE].sum()),
        }

    def check(self, n: int) -> None:
        """The fluid checks, then the couplings'; raise UnstableRun naming the check."""
        self.verify(self.stats(), n)
        for c in self.couplings:
            c.check(self.state, n)

    def verify(self, s: dict[str, float], n: int) -> None:
        """The fluid checks on statistics of step n (:meth:`stats`); whoever computes
        statistics checks them, so no sample is taken of a broken state."""
        t = n * self.time_unit
        if s["nonfinite"]:
            raise UnstableRun("nan", t, f"non-finite populations at {s['nonfinite']} fluid "
                              f"nodes after step {n}")
        ma = s["u_max"] / math.sqrt(CS2)
        if not ma <= self.limits.max_mach:
            raise UnstableRun("mach", t, f"lattice Mach number {ma:.4g} > numerics.max_mach "
                              f"= {self.limits.max_mach:g} after step {n}")
        drift = max(s["rho_max"] - 1.0, 1.0 - s["rho_min"])
        if not drift <= self.limits.max_density_drift:
            raise UnstableRun("density", t, f"density drift max|rho/rho_f - 1| = {drift:.4g} "
                              f"> numerics.max_density_drift = "
                              f"{self.limits.max_density_drift:g} after step {n}")
