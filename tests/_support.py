"""Helpers shared by the tests (a module of its own: tests/browser has a conftest too)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RECORDINGS = ROOT / "assets" / "recordings"
PD = RECORDINGS / "pd_step_7dof.csv"  # PD-tracked step, 7-DOF columns
SMOOTH = RECORDINGS / "vhc_smooth.npz"  # motion exactly on known constraints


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
