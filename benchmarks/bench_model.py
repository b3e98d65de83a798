"""Model benchmarks: batched M, C dq, G against MuJoCo's per-state Python loop; cold/cached start-up."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import semiquad as sq


def _best(f, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def _batched_vs_mujoco(k=10_000):
    import mujoco

    robot = sq.Robot.load()
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (k, robot.n))
    dq = rng.uniform(-3, 3, (k, robot.n))

    def ours():
        robot.mass_matrix(q)
        robot.coriolis_times_dq(q, dq)
        robot.gravity(q)

    model = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    data = mujoco.MjData(model)
    M = np.zeros((robot.n, robot.n))

    def peer():
        for i in range(k):
            data.qpos[:] = q[i]
            data.qvel[:] = dq[i]
            mujoco.mj_fwdPosition(model, data)  # kinematics, CRB inertia qM
            mujoco.mj_fwdVelocity(model, data)  # qfrc_bias = C dq + G
            mujoco.mj_fullM(model, data, M)

    t_ours = _best(ours)
    t_peer = _best(peer, repeat=3)
    return [
        dict(name=f"batched M, C dq, G over {k} states", value=1e3 * t_ours, unit="ms",
             baseline="MuJoCo per-state Python loop", baseline_value=1e3 * t_peer, ratio=t_peer / t_ours),
    ]


def _startup():
    code = "import semiquad; semiquad.Robot.load()"
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "SEMIQUAD_CACHE": d}
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        cold = time.perf_counter() - t
        warm = []
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], env=env, check=True)
            warm.append(time.perf_counter() - t)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import numpy, scipy, sympy"], check=True)
    imports = time.perf_counter() - t
    cached = statistics.median(warm)
    return [
        dict(name="cold derivation + codegen + load (fresh cache)", value=cold, unit="s",
             baseline="cached start-up", baseline_value=cached, ratio=cold / cached),
        dict(name="cached start-up: import semiquad + load default robot", value=cached, unit="s",
             baseline="bare import numpy, scipy, sympy", baseline_value=imports, ratio=cached / imports),
    ]


def run() -> list[dict]:
    return _batched_vs_mujoco() + _startup()
