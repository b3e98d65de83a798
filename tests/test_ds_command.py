"""The double-support controller's compiled command (semiquad.walk.double_support.command, issue 15) equals the
command as it was (tests/_ds_command_reference.py: numpy reference and error, the compiled
distribution, the numpy torque-limited distribution) on the states of a real walk and around them."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from _ds_command_reference import reference_command

from semiquad.walk import design_walk
from semiquad.walk.double_support.command import CompiledCommand
from semiquad.walk.double_support.controller import DoubleSupportController
from semiquad.walk.double_support.force_distribution import distribute
from semiquad.walk.double_support.kernel import kernel

SAME = 1e-12  # the same arithmetic but the reference's 3 x 4 by 4 x 7 product (BLAS's order there)
FACTORIZATIONS = 1e-9  # the torque-limited branch: Householder QR in C against LAPACK's in numpy


def _vector(cmd):
    return np.r_[cmd.u, cmd.F_hind, cmd.F_front, cmd.margin_hind, cmd.margin_front]


def _close(a, b, rel):
    """max |a - b| <= rel * max(1, max |b|) (norm-wise relative)."""
    va, vb = _vector(a), _vector(b)
    return float(np.max(np.abs(va - vb))) <= rel * max(1.0, float(np.max(np.abs(vb))))


@pytest.fixture(scope="module")
def walk_states():
    """The first double support of the shipped MuJoCo walk without the lead-in tracker (its first
    0.4 s reach the QP and the torque-limited branches): its controller and (t, X, dX) samples."""
    pytest.importorskip("mujoco")
    from semiquad.engine import walk_mujoco

    plan = design_walk()
    if kernel(plan.model) is None:
        pytest.skip("no C compiler: no compiled kernel")
    seen: list = []
    original = DoubleSupportController.command

    def recording(self, t, X, dX):
        seen.append((self, float(t), np.array(X, dtype=float), np.array(dX, dtype=float)))
        return original(self, t, X, dX)

    DoubleSupportController.command = recording  # type: ignore[method-assign]
    try:
        r = walk_mujoco(plan, 1, lead_in=0.0)
    finally:
        DoubleSupportController.command = original  # type: ignore[method-assign]
    assert seen, r.status
    ctrl = seen[0][0]
    return ctrl, [(t, X, dX) for c, t, X, dX in seen if c is ctrl]


def _perturbed(ctrl, samples, rng, n):
    """n states near the walk's: its samples' states with small noise, at times over and beyond the plan."""
    out = []
    T = ctrl.plan.duration
    knots = ctrl.plan.spline_pieces()[0]
    for i in range(n):
        t, X, dX = samples[rng.integers(len(samples))]
        X = X + rng.normal(0.0, 2e-3, 7)
        dX = dX + rng.normal(0.0, 5e-2, 7)
        if i % 5 == 0:
            t = float(rng.choice(knots)) if i % 10 == 0 else float(rng.uniform(-0.05, T + 0.05))
        out.append((t, X, dX))
    return out


def test_compiled_command_equals_the_frozen_command(walk_states):
    """Every branch (free, the cone rows' QP, the torque-limited distribution) on the walk's own
    samples and on perturbed ones: the same relaxation flag, and the command to SAME (to
    FACTORIZATIONS in the limited branch)."""
    ctrl, samples = walk_states
    assert ctrl.tau_max is not None and ctrl.compiled
    rng = np.random.default_rng(15)
    states = samples + _perturbed(ctrl, samples, rng, 1500)
    worst: dict[str, float] = {}
    count: dict[str, int] = {}
    for t, X, dX in states:
        new = ctrl.command(t, X, dX)
        ref, branch = reference_command(ctrl, t, X, dX)
        assert new.relaxed == ref.relaxed, (t, branch)
        va, vb = _vector(new), _vector(ref)
        err = float(np.max(np.abs(va - vb))) / max(1.0, float(np.max(np.abs(vb))))
        worst[branch] = max(worst.get(branch, 0.0), err)
        count[branch] = count.get(branch, 0) + 1
        assert np.all(np.abs(new.u) <= ctrl.tau_max)
    assert min(count.get(b, 0) for b in ("free", "qp", "limited")) >= 30, count  # every branch is covered
    assert worst["free"] <= SAME and worst["qp"] <= SAME, worst
    assert worst["limited"] <= FACTORIZATIONS, worst


def test_compiled_command_without_limits(walk_states):
    """tau_max=None: no limited branch, every command the frozen one's to SAME (the QP's too)."""
    ctrl, samples = walk_states
    free = DoubleSupportController(ctrl.model, ctrl.plan, mu=ctrl.mu, margin=ctrl.margin)
    rng = np.random.default_rng(3)
    relaxed = 0
    for t, X, dX in samples[::4] + _perturbed(ctrl, samples, rng, 300):
        new = free.command(t, X, dX)
        ref, branch = reference_command(free, t, X, dX)
        assert branch != "limited" and new.relaxed == ref.relaxed
        assert _close(new, ref, SAME), (t, _vector(new) - _vector(ref))
        relaxed += new.relaxed
    assert relaxed >= 20


def test_compiled_reference_equals_the_plan(walk_states):
    """The C reference equals ReconfigurationPlan.reference at the knots, between them, before the
    start and from the end on (the goal at rest)."""
    ctrl, _ = walk_states
    plan = ctrl.plan
    fast = CompiledCommand(kernel(ctrl.model), plan, kp=ctrl.kp, kd=ctrl.kd, mu=ctrl.mu, margin=ctrl.margin,
                           tau_max=None)
    knots = plan.spline_pieces()[0]
    mid = 0.5 * (knots[1:] + knots[:-1])
    times = np.r_[knots, mid, np.nextafter(knots, np.inf), -1.0, -0.0, plan.duration, plan.duration + 1.0,
                  np.random.default_rng(0).uniform(0, plan.duration, 200)]
    for t in times:
        for a, b in zip(fast.reference(float(t)), plan.reference(float(t))):
            np.testing.assert_allclose(a, b, rtol=0, atol=SAME * max(1.0, float(np.max(np.abs(b)))))
    for a, b in zip(fast.reference(plan.duration + 1.0), (plan.X_goal, np.zeros(7), np.zeros(7))):
        assert np.array_equal(a, b)


def test_compiled_limited_distribution_equals_numpy(walk_states):
    """distribute(tau_max=) compiled (the C torque-limited branch) against numpy's, with the acceleration."""
    ctrl, samples = walk_states
    tau = ctrl.tau_max
    n = 0
    for t, X, dX in samples:
        Xr, dXr, ddXr = ctrl.plan.reference(t)
        e = Xr - X
        e[2:] = [math.remainder(v, 2 * math.pi) for v in e[2:].tolist()]
        ddXc = ddXr + ctrl.kd * (dXr - dX) + ctrl.kp * e
        free = distribute(ctrl.model, X, dX, ddXc, mu=ctrl.mu, margin=ctrl.margin)[0]
        if np.all(np.abs(free.u) <= tau):
            continue
        n += 1
        a, ddXa = distribute(ctrl.model, X, dX, ddXc, mu=ctrl.mu, margin=ctrl.margin, tau_max=tau)
        b, ddXb = distribute(ctrl.model, X, dX, ddXc, mu=ctrl.mu, margin=ctrl.margin, tau_max=tau, compiled=False)
        assert a.relaxed == b.relaxed
        assert _close(a, b, FACTORIZATIONS)
        np.testing.assert_allclose(ddXa, ddXb, rtol=0, atol=FACTORIZATIONS * max(1.0, float(np.max(np.abs(ddXb)))))
    assert n >= 30


def test_infinite_angle_raises_as_before(walk_states):
    """An infinite angle error goes to the Python path, which raises (math.remainder) as it did."""
    ctrl, samples = walk_states
    t, X, dX = samples[0]
    X = X.copy()
    X[3] = np.inf
    with pytest.raises(ValueError):
        reference_command(ctrl, t, X, dX)
    with pytest.raises(ValueError):
        ctrl.command(t, X, dX)


def test_compiled_command_from_two_threads(walk_states):
    """Each thread has its own scratch: the same commands from two threads at once."""
    ctrl, samples = walk_states
    states = samples[::10]
    expected = [_vector(ctrl.command(t, X, dX)) for t, X, dX in states]
    results: list = [None, None]

    def run(k):
        results[k] = [_vector(ctrl.command(t, X, dX)) for t, X, dX in states]

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for r in results:
        assert all(np.array_equal(a, b) for a, b in zip(r, expected))
