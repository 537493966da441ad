"""Shared fixtures: the paper's parameters, a random generator and a short paper run."""

import copy
import os
import pickle
from collections.abc import Iterator

import numpy as np
import pytest

from drake_fxt.config import Config, load_config
from drake_fxt.controllers.paper import control_params
from drake_fxt.math.control import ControlParams


def pytest_configure(config: pytest.Config) -> None:
    """Under pytest-xdist (``-n`` >= 1), one BLAS thread per process.

    The workers are as many as the cores, so OpenBLAS's own threads (one per core
    in each worker) would oversubscribe them.  Set before the workers start, it
    reaches them and every process a test starts; ``-n 0`` keeps the default.
    """
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")


@pytest.fixture(scope="session", autouse=True)
def verify_sweeps_shared_in_this_process() -> Iterator[dict]:
    """``verify``'s fixed-time sweeps, computed once per gains and settings in a process.

    A sweep reads only the controller's gains, never the run, and most ``verify``
    calls of the suite (run in this process through the Python API or ``main``)
    have the paper's gains: each sweep took about 7 s.  The first call with given
    arguments runs the real :func:`~drake_fxt.verification.sweeps.aux_sweep` or
    :func:`~drake_fxt.verification.sweeps.surface_sweep`; later ones get a deep
    copy of its result.  A test that calls the sweeps module itself runs it; a
    subprocess runs its own.
    """
    from drake_fxt.verification import report

    done: dict = {}

    def shared(fn):
        def call(*args, **kwargs):
            key = (fn.__name__, pickle.dumps((args, sorted(kwargs.items()))))
            if key not in done:
                done[key] = fn(*args, **kwargs)
            return copy.deepcopy(done[key])
        return call

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "aux_sweep", shared(report.aux_sweep))
        mp.setattr(report, "surface_sweep", shared(report.surface_sweep))
        yield done


@pytest.fixture(scope="session")
def paper_config() -> Config:
    return load_config()


@pytest.fixture()
def P(paper_config: Config) -> ControlParams:
    return control_params(paper_config.controller.params)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def short_paper_run():
    """A 1 s run of the paper config and its closed-loop derivatives, shared by the modules."""
    from drake_fxt.config import config_from_yaml_text
    from drake_fxt.run import simulate
    from drake_fxt.verification.trajectory import derivatives

    res = simulate(config_from_yaml_text("scenario:\n  t_final: 1.0\n"))
    return res, derivatives(res)
