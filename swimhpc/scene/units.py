"""SI <-> model units.

The paper works in dimensionless model units (section 2.2: s_t = 1 ms, s_l = 50 um,
s_m = 5.2e-13 kg for the bead models; section 2.3: s_L = 7.57e-7 m, s_M = 4.348e-16 kg,
s_T = 4.54e-8 s for the lattice Boltzmann capsules, whose model units are lattice units).
A scene written in SI names these scales in its ``[units]`` table; every value with a
dimension (exponents of mass, length, time in :class:`~swimhpc.scene.fields.Field.dim`) is
divided by ``mass**a * length**b * time**c`` on load.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the paper's conversion factors (model unit in SI)
PAPER_BEAD_SCALES = {"length": 50e-6, "mass": 5.2e-13, "time": 1e-3}
PAPER_LBM_SCALES = {"length": 7.57e-7, "mass": 4.348e-16, "time": 4.54e-8}


@dataclass(frozen=True)
class Scales:
    """The model units expressed in SI: metres, kilograms and seconds per model unit."""

    length: float
    mass: float
    time: float

    def factor(self, dim: tuple[int, int, int]) -> float:
        """SI value / model value for a quantity of dimension ``dim`` (M, L, T exponents)."""
        m, l, t = dim
        return self.mass**m * self.length**l * self.time**t

    def to_model(self, value: float, dim: tuple[int, int, int]) -> float:
        return value / self.factor(dim)

    def to_si(self, value: float, dim: tuple[int, int, int]) -> float:
        return value * self.factor(dim)


SI_SYMBOLS = ("kg", "m", "s")
MODEL_SYMBOLS = ("model_mass", "model_length", "model_time")


def unit_string(dim: tuple[int, int, int], symbols: tuple[str, str, str] = SI_SYMBOLS) -> str:
    """CF-style unit string of a quantity with dimension ``dim`` (M, L, T exponents), e.g.
    'm s-1' (SI) or 'model_length model_time-1' (``symbols=MODEL_SYMBOLS``)."""
    parts = []
    for sym, power in zip(symbols, dim):
        if power == 1:
            parts.append(sym)
        elif power:
            parts.append(f"{sym}{power}")
    return " ".join(parts) or "1"


def si_unit(dim: tuple[int, int, int]) -> str:
    return unit_string(dim, SI_SYMBOLS)
