"""Constraint sets: eq. (36), polynomial derivatives, general phase, mirror, errors."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.vhc.constraints import (
    ConstraintError,
    ConstraintSet,
    linear_constraints,
    mirror,
    mirror_configuration,
    polynomial_constraints,
)
from semiquad.vhc.gait import C1_DEFINITION, C2_DEFINITION


def test_linear_passes_through_both_configurations():
    for d in (C1_DEFINITION, C2_DEFINITION):
        cs = linear_constraints(**d)
        np.testing.assert_allclose(cs.q(d["theta0"]), [d["theta0"], *d["phi0"]], atol=1e-14)
        np.testing.assert_allclose(cs.q(d["thetap"]), [d["thetap"], *d["phip"]], atol=1e-14)
        np.testing.assert_allclose(cs.d2q_dtheta2(2.9), 0.0)
        # the thesis's procedure: K = (phi0 - phip) / (theta0 - thetap), PQ = [K, phip - K thetap]
        K = (np.array(d["phi0"]) - d["phip"]) / (d["theta0"] - d["thetap"])
        np.testing.assert_allclose(cs.coeffs[1:, 0], K, rtol=1e-14)
        np.testing.assert_allclose(cs.coeffs[1:, 1], np.array(d["phip"]) - K * d["thetap"], rtol=1e-13)


def test_c1_c2_intersect_near_2_910():
    c1, c2 = linear_constraints(**C1_DEFINITION), linear_constraints(**C2_DEFINITION)
    th = np.linspace(2.89, 2.93, 40001)
    gap = np.max(np.abs(c1.q(th) - c2.q(th)), axis=-1)
    k = int(np.argmin(gap))
    assert abs(th[k] - 2.910) < 1e-3
    assert gap[k] < 3e-3  # "to within 3 mrad in every joint" (errata)


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_polynomial_derivatives_match_finite_differences(order, rng):
    coeffs = rng.normal(size=(4, order + 1))
    cs = polynomial_constraints(coeffs)
    assert cs.n == 5 and cs.phase == "q1"
    th = rng.uniform(-1, 1, 7)
    h = 1e-5
    np.testing.assert_allclose(cs.q(th)[:, 0], th)
    np.testing.assert_allclose(cs.dq_dtheta(th), (cs.q(th + h) - cs.q(th - h)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(cs.d2q_dtheta2(th), (cs.dq_dtheta(th + h) - cs.dq_dtheta(th - h)) / (2 * h), atol=1e-6)


def test_general_phase_variable(rng):
    c = rng.normal(size=(5, 3))
    cs = polynomial_constraints(c, phase="general")
    th = np.array([0.3, 0.7])
    np.testing.assert_allclose(cs.q(th), np.stack([np.polyval(r, th) for r in c], axis=-1))
    q, dq, ddq = cs.state(th, np.array([0.5, -1.0]), np.array([2.0, 0.1]))
    np.testing.assert_allclose(dq, cs.dq_dtheta(th) * np.array([0.5, -1.0])[:, None])


def test_mirror_maps_every_configuration(rng):
    for cs in (linear_constraints(**C1_DEFINITION), polynomial_constraints(rng.normal(size=(4, 4)))):
        m = mirror(cs)
        th = rng.uniform(2.0, 3.0, 9)
        np.testing.assert_allclose(m.q(np.pi - th), mirror_configuration(cs.q(th)), atol=1e-11)
        np.testing.assert_allclose(mirror(m).coeffs, cs.coeffs, atol=1e-10)
        assert m.phase == "q1"
    md = mirror(linear_constraints(**C1_DEFINITION)).definition
    np.testing.assert_allclose(linear_constraints(md["theta0"], md["phi0"], md["thetap"], md["phip"]).coeffs,
                               mirror(linear_constraints(**C1_DEFINITION)).coeffs, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(theta0=2.9, phi0=[0, 0, 0, 0], thetap=2.9, phip=[1, 1, 1, 1]), "must differ"),
        (dict(theta0=2.9, phi0=[0, 0, 0], thetap=2.8, phip=[1, 1, 1, 1]), r"phip: expected 3 values, found 4"),
        (dict(theta0=float("nan"), phi0=[0] * 4, thetap=2.8, phip=[1] * 4), "theta0: expected a finite"),
        (dict(theta0=2.9, phi0=[0, np.inf, 0, 0], thetap=2.8, phip=[1] * 4), "phi0: expected finite"),
        (dict(theta0="x", phi0=[0] * 4, thetap=2.8, phip=[1] * 4), "theta0: expected a number"),
    ],
)
def test_linear_errors(kwargs, match):
    with pytest.raises(ConstraintError, match=match):
        linear_constraints(**kwargs)


def test_q1_phase_requires_identity_row():
    with pytest.raises(ConstraintError, match="requires Phi_1"):
        ConstraintSet(np.array([[2.0, 0.0], [1.0, 0.0]]), "q1")


def test_equality_by_content():
    a = linear_constraints(**C1_DEFINITION, name="C1")
    b = linear_constraints(**C1_DEFINITION, name="C1")
    assert a == b and hash(a) == hash(b) and a is not b
    assert a != linear_constraints(**C2_DEFINITION, name="C1")
    assert a != a.with_name("other")
    from semiquad.vhc.gait import thesis_balanced_gait

    assert thesis_balanced_gait() == thesis_balanced_gait()


def test_derivatives_equal_numpy_polyder_for_every_order():
    """Phi' and Phi'' of polynomial sets of order 0 to 5 against np.polyder row by row."""
    rng = np.random.default_rng(7)
    th = np.linspace(-1.0, 2.0, 9)
    for m in range(1, 7):
        c = rng.normal(size=(3, m))
        cs = ConstraintSet(c, phase="general")
        for k, got in ((1, cs.dq_dtheta(th)), (2, cs.d2q_dtheta2(th))):
            ref = np.stack([np.polyval(np.polyder(r, k), th) if m > k else np.zeros_like(th) for r in c], axis=-1)
            np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13)
