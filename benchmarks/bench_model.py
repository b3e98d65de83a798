"""Model benchmarks: one-state plant evaluation (numpy path vs compiled vs MuJoCo's mj_forward, BLAS
pinned and default), BLAS pinning on small expm/qr, batched M, C dq, G; cold/cached start-up.

Run: OPENBLAS_NUM_THREADS unset, ``python -m benchmarks model``; every row is a ratio against a
baseline measured in the same run (median of 7 repeats of a timed loop).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import semiquad as sq
from benchmarks import per_call
from semiquad.blas import blas_limit, blas_threads, single_threaded_blas


def _best(f, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def _row(name, value, baseline, baseline_value, unit="us"):
    return dict(name=name, value=value, unit=unit, baseline=baseline, baseline_value=baseline_value,
                ratio=baseline_value / value)


def _plant_one_state():
    """M, h, J, Jdot dX for one state of the 7-DOF model; M, C dq, G and ddq of the pinned chain."""
    import mujoco

    robot = sq.Robot.load()
    numpy_robot = sq.Robot(robot.params, compiled=False)
    model = sq.FloatingModel(robot.params)
    numpy_model = sq.FloatingModel(robot.params, compiled=False)
    if model.compiled is None:
        raise RuntimeError("no C compiler: the compiled rows cannot be measured")
    rng = np.random.default_rng(0)
    X, dX, u = rng.uniform(-3, 3, 7), rng.uniform(-3, 3, 7), rng.uniform(-1, 1, 4)
    q, dq, uq = rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5), rng.uniform(-1, 1, 4)

    def separate():  # the slow path: four generated functions, C from the Christoffel matrix
        numpy_model.mass_matrix(X)
        numpy_model.bias(X, dX)
        numpy_model.joint_jacobians(X)
        numpy_model.joint_jacobian_dot_dq(X, dX)

    mj = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    data = mujoco.MjData(mj)
    data.qpos[:], data.qvel[:], data.ctrl[:] = q, dq, uq

    def mj_forward():
        mujoco.mj_forward(mj, data)

    rows = []
    default = blas_threads()
    for label, ctx in ((f"default BLAS ({default} threads)", lambda: blas_limit(default)),
                       ("BLAS pinned to 1 thread", single_threaded_blas)):
        with ctx():
            t_sep = per_call(separate, k=500)
            t_npf = per_call(lambda: numpy_model.step_terms(X, dX))
            t_c = per_call(lambda: model.step_terms(X, dX))
            t_mj = per_call(mj_forward)
            t_solve_np = per_call(lambda: numpy_model.solve(X, dX, u, contact="double"), k=500)
            t_solve_c = per_call(lambda: model.solve(X, dX, u, contact="double"))
            t_pin_np = per_call(lambda: numpy_robot.dynamics_terms(q, dq))
            t_pin_c = per_call(lambda: robot.dynamics_terms(q, dq))
            t_fwd_np = per_call(lambda: numpy_robot.forward_dynamics(q, dq, uq), k=500)
            t_fwd_c = per_call(lambda: robot.forward_dynamics(q, dq, uq))
        us = 1e6
        rows += [
            _row(f"7-DOF plant M, h, J, Jdot dX, one state, compiled step_terms [{label}]", us * t_c,
                 "numpy path (mass_matrix, bias, joint_jacobians, joint_jacobian_dot_dq)", us * t_sep),
            _row(f"7-DOF plant, one state, numpy fused step_terms (fallback) [{label}]", us * t_npf,
                 "numpy path (separate functions)", us * t_sep),
            _row(f"7-DOF plant, one state, compiled step_terms [{label}]", us * t_c,
                 "MuJoCo mj_forward, pinned 5-link chain (ratio > 1: ours faster)", us * t_mj),
            _row(f"7-DOF double-support solve, one state, compiled [{label}]", us * t_solve_c,
                 "numpy solve", us * t_solve_np),
            _row(f"pinned M, C dq, G, one state, compiled dynamics_terms [{label}]", us * t_pin_c,
                 "MuJoCo mj_forward, same chain", us * t_mj),
            _row(f"pinned M, C dq, G, one state, numpy dynamics_terms [{label}]", us * t_pin_np,
                 "MuJoCo mj_forward, same chain", us * t_mj),
            _row(f"pinned forward_dynamics, one state, compiled [{label}]", us * t_fwd_c,
                 "numpy forward_dynamics", us * t_fwd_np),
        ]
    return rows


def _blas_small_matrices(k=400, n=12):
    """A Riccati-like loop: expm of a (2n, 2n) and qr of a (n, n) matrix, k times."""
    from scipy.linalg import expm

    rng = np.random.default_rng(1)
    A = rng.standard_normal((k, 2 * n, 2 * n)) * 0.1
    B = rng.standard_normal((k, n, n))

    def loop():
        for i in range(k):
            expm(A[i])
            np.linalg.qr(B[i])

    default = blas_threads()
    loop()
    with blas_limit(default):
        t_default = statistics.median(_best(loop, 1) for _ in range(5))
    with single_threaded_blas():
        t_pinned = statistics.median(_best(loop, 1) for _ in range(5))
    return [_row(f"{k} x (expm {2 * n}x{2 * n} + qr {n}x{n}), BLAS pinned to 1 thread", 1e3 * t_pinned,
                 f"default BLAS ({default} threads)", 1e3 * t_default, unit="ms")]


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
    return _plant_one_state() + _blas_small_matrices() + _batched_vs_mujoco() + _startup()
