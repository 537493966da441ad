"""Shared fixtures: the paper's parameters, a random generator and a short paper run."""

import os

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
