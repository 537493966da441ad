"""Shared fixtures: the paper's parameters and a random generator."""

import numpy as np
import pytest

from drake_fxt.config import Config, load_config
from drake_fxt.controllers.paper import control_params
from drake_fxt.math.control import ControlParams


@pytest.fixture(scope="session")
def paper_config() -> Config:
    return load_config()


@pytest.fixture()
def P(paper_config: Config) -> ControlParams:
    return control_params(paper_config.controller.params)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)
