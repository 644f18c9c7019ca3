"""The MPI start-up watchdog's setting ($SWIMHPC_MPI_INIT_TIMEOUT): default, override, 0 (off)
and bad values (an error naming the variable). The watchdog itself is tested against a real
hang in tests/slurm/test_slurm_e2e.py (a stale MPICH segment)."""

from __future__ import annotations

import pytest

from swimhpc.errors import InputError
from swimhpc.execution.mpi import INIT_TIMEOUT_ENV, INIT_TIMEOUT_S, comm_world, init_timeout


def test_default_and_override(monkeypatch):
    monkeypatch.delenv(INIT_TIMEOUT_ENV, raising=False)
    assert init_timeout() == INIT_TIMEOUT_S == 300.0
    monkeypatch.setenv(INIT_TIMEOUT_ENV, "12.5")
    assert init_timeout() == 12.5
    monkeypatch.setenv(INIT_TIMEOUT_ENV, "0")
    assert init_timeout() == 0.0


@pytest.mark.parametrize("bad", ["abc", "-1", "nan", "inf", "1e12"])
def test_bad_values_name_the_variable(monkeypatch, bad):
    monkeypatch.setenv(INIT_TIMEOUT_ENV, bad)
    with pytest.raises(InputError, match=INIT_TIMEOUT_ENV):
        init_timeout()


def test_not_launched_means_no_mpi(monkeypatch):
    for var in ("PMI_RANK", "PMI_SIZE", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS",
                "HYDRA_CONTROL_FD", "PMI_FD"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv(INIT_TIMEOUT_ENV, "abc")  # not even read outside a launcher
    assert comm_world() is None
