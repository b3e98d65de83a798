"""Shared fixtures: robots of several sizes built once per session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import semiquad as sq
from semiquad.params import params_from_dict

ROOT = Path(__file__).resolve().parent.parent


def chain_dict(n: int, seed: int = 1) -> dict:
    """A random but physical n-link chain as a parameter mapping."""
    rng = np.random.default_rng(seed)
    l = rng.uniform(0.1, 0.5, n)
    return {
        "robot": {"name": f"chain{n}", "g": 9.81, "N": 30.0, "N_exponent": 2},
        "links": {
            "l": l.tolist(),
            "s": (l * rng.uniform(0.1, 0.9, n)).tolist(),
            "m": rng.uniform(0.2, 3.0, n).tolist(),
            "Iy": rng.uniform(1e-3, 5e-2, n).tolist(),
        },
        "motors": {"Ia": rng.uniform(1e-6, 1e-5, n - 1).tolist()},
    }


@pytest.fixture(scope="session")
def semiquad_robot() -> sq.Robot:
    return sq.Robot.load()


@pytest.fixture(scope="session", params=[2, 3, 5], ids=["acrobot", "3-link", "semiquad"])
def any_robot(request, semiquad_robot) -> sq.Robot:
    if request.param == 5:
        return semiquad_robot
    return sq.Robot(params_from_dict(chain_dict(request.param), source=f"chain{request.param}"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
