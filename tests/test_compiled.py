"""The fused one-state functions: compiled C against the numpy code and an independent second method;
the private, hash-verified code cache."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

import semiquad as sq
from semiquad.errors import CodegenError
from semiquad.model import cache, codegen, compiled
from semiquad.model.floating import floating_from_pinned

needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def models(semiquad_robot):
    return sq.FloatingModel(semiquad_robot.params), sq.FloatingModel(semiquad_robot.params, compiled=False)


def _scale(*arrays):
    return max(float(np.abs(a).max()) for a in arrays)


@needs_cc
def test_floating_step_terms_compiled_equal_numpy_and_separate_functions(models, rng):
    fast, slow = models
    assert fast.compiled is not None and slow.compiled is None
    for _ in range(20):
        X, dX = rng.uniform(-3, 3, 7), rng.uniform(-4, 4, 7)
        a, b = fast.step_terms(X, dX), slow.step_terms(X, dX)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * _scale(y))
        # a second method: h from the Christoffel matrix of eq. (6), Jacobians from their own functions
        np.testing.assert_allclose(a.M, slow.mass_matrix(X), rtol=0, atol=1e-12 * _scale(a.M))
        np.testing.assert_allclose(a.h, slow.bias(X, dX), rtol=0, atol=1e-12 * _scale(a.h))
        np.testing.assert_allclose(a.J, slow.feet_jacobian(X), rtol=0, atol=1e-14)
        Jd = slow.joint_jacobian_dot_dq(X, dX)
        np.testing.assert_allclose(a.Jdot_dX, np.concatenate([Jd[0], Jd[5]]), rtol=0, atol=1e-12 * _scale(Jd))


def test_step_terms_batch_equals_one_state(models, rng):
    fast, _ = models
    X, dX = rng.uniform(-3, 3, (5, 7)), rng.uniform(-4, 4, (5, 7))
    batch = fast.step_terms(X, dX)
    assert batch.M.shape == (5, 7, 7) and batch.J.shape == (5, 4, 7) and batch.Jdot_dX.shape == (5, 4)
    one = fast.step_terms(X[3], dX[3])
    for x, y in zip(batch, one):
        np.testing.assert_allclose(x[3], y, rtol=0, atol=1e-12 * _scale(y))


@needs_cc
@pytest.mark.parametrize("contact", ["double", "hind", "front", "flight"])
def test_floating_solve_compiled_equals_numpy(models, semiquad_robot, rng, contact):
    fast, slow = models
    for _ in range(10):
        X, dX = floating_from_pinned(semiquad_robot, rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5))
        u = rng.uniform(-2, 2, 4)
        a, b = fast.solve(X, dX, u, contact), slow.solve(X, dX, u, contact)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-11 * max(_scale(*b), 1.0))
        # the constraint the solve enforces: the active feet do not accelerate
        t = slow.step_terms(X, dX)
        rows = {"double": [0, 1, 2, 3], "hind": [0, 1], "front": [2, 3], "flight": []}[contact]
        acc = t.J[rows] @ a.ddX + t.Jdot_dX[rows]
        np.testing.assert_allclose(acc, 0.0, atol=1e-9)


@needs_cc
def test_pinned_terms_and_forward_dynamics_compiled_equal_numpy(any_robot, rng):
    slow = sq.Robot(any_robot.params, compiled=False)
    n = any_robot.n
    for _ in range(20):
        q, dq, u = rng.uniform(-3, 3, n), rng.uniform(-4, 4, n), rng.uniform(-2, 2, n - 1)
        a, b = any_robot.dynamics_terms(q, dq), slow.dynamics_terms(q, dq)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * _scale(y))
        np.testing.assert_allclose(a.c, slow.coriolis(q, dq) @ dq, rtol=0, atol=1e-12 * _scale(a.c))
        f, g = any_robot.forward_dynamics(q, dq, u), slow.forward_dynamics(q, dq, u)
        np.testing.assert_allclose(f, g, rtol=0, atol=1e-11 * _scale(g))


@needs_cc
def test_pinned_reduced_terms_compiled_equal_numpy_and_the_definition(any_robot, rng):
    """The batched C kernel of eqs. (12)-(13) against the numpy code and alpha = M Phi',
    beta = M Phi'' + C(Phi, Phi') Phi', gamma = G from the separate generated functions."""
    slow = sq.Robot(any_robot.params, compiled=False)
    n = any_robot.n
    q, d1, d2 = (rng.uniform(-3, 3, (4, 7, n)) for _ in range(3))
    fast_terms, slow_terms = any_robot.reduced_terms(q, d1, d2), slow.reduced_terms(q, d1, d2)
    M = slow.mass_matrix(q)
    definition = (np.einsum("...ij,...j->...i", M, d1),
                  np.einsum("...ij,...j->...i", M, d2) + np.einsum("...ij,...j->...i", slow.coriolis(q, d1), d1),
                  slow.gravity(q))
    for a, b, c in zip(fast_terms, slow_terms, definition):
        assert a.shape == (4, 7, n)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * _scale(b))
        np.testing.assert_allclose(a, c, rtol=0, atol=1e-11 * _scale(c))
    one = any_robot.reduced_terms(q[0, 0], d1[0, 0], d2[0, 0])  # a single point
    for a, b in zip(one, fast_terms):
        np.testing.assert_allclose(a, b[0, 0], rtol=0, atol=1e-12 * _scale(b))


def _curve_definition(robot, q, d1, d2):
    """The CurveTerms from the separate generated functions: eqs. (12)-(13) from M, C and G, the swing
    foot, its Jacobian, the COM, and J_m = sum_k m_k J_k with its velocity product."""
    M = robot.mass_matrix(q)
    mv = lambda A, x: np.einsum("...ij,...j->...i", A, x)  # noqa: E731
    m = robot.params.m
    Jm = np.einsum("k,...kij->...ij", m, robot.link_com_jacobians(q))
    Jdm = np.einsum("k,...ki->...i", m, robot.link_com_jacobian_dot_dq(q, d1))
    return (mv(M, d1), mv(M, d2) + mv(robot.coriolis(q, d1), d1), robot.gravity(q), robot.swing_foot(q),
            robot.swing_foot_velocity(q, d1), robot.com(q), mv(Jm, d1), mv(Jm, d2) + Jdm)


@pytest.mark.parametrize("compiled_code", [True, False], ids=["C", "numpy"])
def test_pinned_curve_terms_equal_the_definition(any_robot, rng, compiled_code):
    """Robot.curve_terms (the batched C kernel, or the numpy fallback) against the separate generated
    functions, for batches, a single point and (C) the numpy fallback itself."""
    if compiled_code and any_robot.compiled is None:
        pytest.skip("no C compiler")
    robot = any_robot if compiled_code else sq.Robot(any_robot.params, compiled=False)
    slow = sq.Robot(any_robot.params, compiled=False)
    n = any_robot.n
    q, d1, d2 = (rng.uniform(-3, 3, (4, 7, n)) for _ in range(3))
    terms = robot.curve_terms(q, d1, d2)
    numpy_terms = slow.curve_terms(q, d1, d2)
    for name, a, b, c in zip(terms._fields, terms, numpy_terms, _curve_definition(slow, q, d1, d2)):
        assert a.shape == c.shape, name
        np.testing.assert_allclose(a, c, rtol=0, atol=1e-12 * _scale(c), err_msg=name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * _scale(b), err_msg=name)
    one = robot.curve_terms(q[1, 2], d1[1, 2], d2[1, 2])
    for name, a, b in zip(terms._fields, one, terms):
        np.testing.assert_allclose(a, b[1, 2], rtol=0, atol=1e-12 * _scale(b), err_msg=name)


def test_stance_force_from_curve_terms_equals_eq_8(any_robot, rng):
    """On a motion dq = Phi' dtheta, ddq = Phi' ddtheta + Phi'' dtheta^2 the stance force is
    J_m Phi' ddtheta + (J_m Phi'' + dJ_m/dt Phi') dtheta^2 + m g e_y (what profile() uses)."""
    n = any_robot.n
    q, d1, d2 = (rng.uniform(-3, 3, (30, n)) for _ in range(3))
    dth, ddth = rng.uniform(-2, 2, (30, 1)), rng.uniform(-2, 2, (30, 1))
    t = any_robot.curve_terms(q, d1, d2)
    F = t.momentum_rate * ddth + t.momentum_curvature * dth**2
    F[:, 1] += any_robot.params.m.sum() * any_robot.params.g
    ref = any_robot.stance_force(q, d1 * dth, d1 * ddth + d2 * dth**2)
    np.testing.assert_allclose(F, ref, rtol=0, atol=1e-12 * _scale(ref))


@needs_cc
def test_reduced_coefficients_compiled_equal_numpy(semiquad_robot):
    from semiquad.vhc.gait import thesis_sets
    from semiquad.vhc.reduced import coefficients

    slow = sq.Robot(semiquad_robot.params, compiled=False)
    th = np.linspace(2.6, 3.1, 161)
    for cs in thesis_sets().values():
        for a, b in zip(coefficients(semiquad_robot, cs, th), coefficients(slow, cs, th)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * _scale(b))


def test_floating_public_jacobians_match_finite_differences(models, rng):
    fast, _ = models
    X, dX = rng.uniform(-3, 3, 7), rng.uniform(-3, 3, 7)
    h = 1e-6
    for pos, jac, jdot in ((fast.joint_positions, fast.joint_jacobians, fast.joint_jacobian_dot_dq),):
        fd = np.stack([(pos(X + h * e) - pos(X - h * e)) / (2 * h) for e in np.eye(7)], axis=-1)
        np.testing.assert_allclose(jac(X), fd, atol=1e-8)
        Jd_fd = (jac(X + h * dX) - jac(X - h * dX)) / (2 * h) @ dX
        np.testing.assert_allclose(jdot(X, dX), Jd_fd, atol=1e-7)
    Jc = fast.link_com_jacobians(X)
    Jcd = fast.link_com_jacobian_dot_dq(X, dX)
    Jc_fd = (fast.link_com_jacobians(X + h * dX) - fast.link_com_jacobians(X - h * dX)) / (2 * h)
    np.testing.assert_allclose(Jcd, Jc_fd @ dX, atol=1e-7)
    assert Jc.shape == (5, 2, 7)


def test_no_compiler_falls_back_to_numpy(monkeypatch, semiquad_robot, rng):
    monkeypatch.setenv("SEMIQUAD_COMPILE", "0")
    monkeypatch.setattr(compiled, "_loaded", {})
    assert compiled.load_compiled("pinned", 5) is None
    robot = sq.Robot(semiquad_robot.params)
    assert robot.compiled is None
    q, dq = rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5)
    np.testing.assert_allclose(robot.forward_dynamics(q, dq), semiquad_robot.forward_dynamics(q, dq), rtol=1e-11)


# --- the code cache (issue 17, item 7) ----------------------------------------------------------------


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("SEMIQUAD_CACHE", str(d))
    monkeypatch.setattr(codegen, "_loaded", {})
    monkeypatch.setattr(compiled, "_loaded", {})
    return d


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX permissions")
@pytest.mark.parametrize("bits", [stat.S_IWGRP, stat.S_IWOTH])
def test_cache_writable_by_others_is_refused(fresh_cache, bits):
    fresh_cache.mkdir(mode=0o700)
    os.chmod(fresh_cache, 0o700 | bits)
    with pytest.raises(CodegenError, match="expected a directory only you can write, found mode 7"):
        codegen.load_model_module("pinned", 2)
    assert list(fresh_cache.iterdir()) == []


def test_cache_is_created_private(fresh_cache):
    codegen.load_model_module("pinned", 2)
    assert stat.S_IMODE(fresh_cache.stat().st_mode) == 0o700
    (py,) = fresh_cache.glob("pinned_n2_*.py")
    assert (py.parent / (py.name + ".sha256")).read_text().strip() == cache.digest(py.read_bytes())


def test_tampered_module_is_not_executed_but_rebuilt(fresh_cache):
    first = codegen.load_model_module("pinned", 2)
    (py,) = fresh_cache.glob("pinned_n2_*.py")
    py.write_text(py.read_text().replace("import math", "raise SystemExit('tampered code ran')", 1))
    codegen._loaded.clear()
    again = codegen.load_model_module("pinned", 2)  # SystemExit here would fail the test
    p = np.linspace(0.1, 1.0, again.NPARAMS)
    np.testing.assert_array_equal(again.mass_matrix([0.3, 0.4], p), first.mass_matrix([0.3, 0.4], p))
    assert cache.read_verified(py) is not None


@needs_cc
def test_tampered_library_is_rebuilt(fresh_cache, rng):
    lib = compiled.load_compiled("pinned", 2)
    (so,) = fresh_cache.glob("pinned_n2_*.so")
    good = so.read_bytes()
    bad = so.with_name("bad.so")  # replaced, not written in place: this process has the library mapped
    bad.write_bytes(good[:-16] + bytes(16))
    os.replace(bad, so)
    assert cache.read_verified(so) is None
    compiled._loaded.clear()
    again = compiled.load_compiled("pinned", 2)
    assert again is not None and again is not lib and so.read_bytes() == good


def test_failed_write_leaves_no_temporary_file(fresh_cache, monkeypatch):
    fresh_cache.mkdir(mode=0o700)

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache.os, "replace", boom)
    with pytest.raises(OSError, match="No space"):
        cache.write_verified(fresh_cache / "x.py", b"print('hi')\n")
    assert list(fresh_cache.iterdir()) == []


def test_codegen_failure_leaves_nothing(fresh_cache, monkeypatch):
    def fail(kind, n):
        raise ValueError("derivation failed")

    monkeypatch.setattr(codegen, "render_module", fail)
    with pytest.raises(CodegenError, match="derivation failed"):
        codegen.load_model_module("pinned", 2)
    assert list(fresh_cache.iterdir()) == []
