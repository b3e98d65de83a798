"""Identification of SemiQuad's parameters (issue 4): acceptance of the shipped default, the fitter on
a synthetic problem with a known answer, the identifiability report, the target-file loader, the CLI.

The acceptance checks recompute every fact independently of the fitter: periods and turning points by
time integration of eq. (12) (``reduced.integrate``), not by the closed form the fitter uses; the
C1/C2 intersection by a least-squares solve written here from eqs. (37)-(38).
"""

from __future__ import annotations

import copy
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import semiquad as sq
from semiquad.model.params import load_params
from semiquad.model.symmetry import is_front_back_symmetric
from semiquad.synthesis.identify import (
    IdentifyError,
    evaluate,
    fit,
    identifiability,
    load_problem,
    params_from_values,
    problem_from_dict,
    values_from_params,
)
from semiquad.vhc.gait import (
    C1_DEFINITION,
    C2_DEFINITION,
    compute_gait,
    thesis_balanced_gait,
    thesis_sets,
)
from semiquad.vhc.reduced import acceleration, integrate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ROOT / "assets" / "identify" / "thesis.toml"
SHIPPED = ROOT / "assets" / "robots" / "semiquad.toml"


# --- independent computations ----------------------------------------------------------------------


def intersection_theta() -> float:
    """theta where the lines of eqs. (37) and (38) come closest over q2..q5 (least squares)."""
    def line(d):
        phi0, phip = np.array(d["phi0"]), np.array(d["phip"])
        K = (phi0 - phip) / (d["theta0"] - d["thetap"])
        return K, phip - K * d["thetap"]

    K1, c1 = line(C1_DEFINITION)
    K2, c2 = line(C2_DEFINITION)
    dK, dc = K1 - K2, c1 - c2
    return float(-(dK @ dc) / (dK @ dK))


def period_and_turning(robot, cs, theta0):
    """Full period [s] (second turning point) and first turning point [rad] by time integration."""
    half = integrate(robot, cs, theta0, 0.0, stop_at=("turning",), turning_count=1)
    full = integrate(robot, cs, theta0, 0.0, stop_at=("turning",), turning_count=2)
    assert half.end == "turning" and full.end == "turning"
    return float(full.t[-1]), float(half.theta[-1]), full


@pytest.fixture(scope="module")
def shipped():
    robot = sq.Robot.load(SHIPPED)
    sets = thesis_sets()
    T1, th1, m1 = period_and_turning(robot, sets["C1"], C1_DEFINITION["theta0"])
    T2, th2, m2 = period_and_turning(robot, sets["C2"], th1)
    return dict(robot=robot, sets=sets, T1=T1, th1=th1, T2=T2, th2=th2, m1=m1, m2=m2)


# --- acceptance on the shipped default ---------------------------------------------------------------


def test_intersection_is_near_2_910():
    assert abs(intersection_theta() - 2.910) < 5e-4


def test_shipped_period_of_C1(shipped):
    assert abs(shipped["T1"] - 2.0668) <= 0.002 * 2.0668


def test_shipped_C1_turns_at_the_intersection(shipped):
    assert abs(shipped["th1"] - intersection_theta()) <= 5e-4


def test_shipped_C2_turns_at_its_initial_configuration(shipped):
    assert abs(shipped["th2"] - 2.79) <= 5e-4


def test_shipped_gait_period(shipped):
    assert abs(shipped["T1"] + shipped["T2"] - 4.78) <= 0.005 * 4.78
    # the gait machinery (closed form, four half swings) agrees with the integrated periods
    g = compute_gait(shipped["robot"], thesis_balanced_gait())
    np.testing.assert_allclose(g.period, shipped["T1"] + shipped["T2"], rtol=1e-5)


def test_shipped_feet_on_the_ground(shipped):
    robot, sets = shipped["robot"], shipped["sets"]
    assert np.allclose(robot.joint_positions(sets["C1"].q(2.895))[0], 0.0)  # stance foot pinned at origin
    for cs, theta in [(sets["C1"], C1_DEFINITION["theta0"]), (sets["C2"], shipped["th2"]), (sets["C2"], 2.79)]:
        y = float(robot.swing_foot(cs.q(theta))[1])
        assert abs(y) <= 1e-3, (cs.name, theta, y)


@pytest.mark.parametrize("which", ["m1", "m2"])
def test_shipped_stance_force_inside_friction_cone(shipped, which):
    robot, motion = shipped["robot"], shipped[which]
    cs = shipped["sets"]["C1" if which == "m1" else "C2"]
    ddth = acceleration(robot, cs, motion.theta, motion.dtheta)
    q, dq, ddq = cs.state(motion.theta, motion.dtheta, ddth)
    F = robot.stance_force(q, dq, ddq)
    assert len(motion.t) > 20
    assert np.all(F[:, 1] > 0)
    assert np.all(np.abs(F[:, 0]) <= 0.6 * F[:, 1])
    rep = compute_gait(robot, thesis_balanced_gait(mu=0.6)).report
    assert all(c.ok for c in rep.checks if c.name in ("contact", "friction", "clearance"))


def test_shipped_respects_the_priors():
    p = load_params(SHIPPED)
    assert is_front_back_symmetric(p)
    np.testing.assert_allclose(p.s[2], p.l[2] / 2, rtol=1e-6)
    assert np.all((p.s > 0) & (p.s < p.l))
    assert np.all(np.sqrt(p.Iy / p.m) <= 0.5 * p.l * (1 + 1e-6))
    assert p.m[1] > p.m[0]  # thighs heavier than shins
    assert 3.0 <= p.total_mass <= 10.0
    assert "identified, not measured" in p.provenance
    text = SHIPPED.read_text()
    assert "IDENTIFIED, NOT MEASURED" in text and "thesis.toml" in text
    assert p.limits.q_min is not None and p.limits.tau_max is not None
    assert (p.N, p.N_exponent, p.g) == (50.0, 1.0, 9.81)
    np.testing.assert_allclose(p.Ia, 1e-5)


# --- the fitter on a synthetic problem with a known truth ----------------------------------------------

TRUTH = dict(l_shin=0.18, l_thigh=0.19, l_platform=0.48, com_shin=0.40, com_thigh=0.60, m_shin=0.52,
             m_thigh=1.09, m_platform=3.1, k_shin=0.29, k_thigh=0.28, k_platform=0.49)
FREE = ("l_thigh", "l_platform", "com_thigh", "m_platform")


def thesis_data() -> dict:
    return tomllib.loads(TARGETS.read_text(encoding="utf-8"))


def synthetic_data(truth_robot, perturb: dict[str, float]) -> dict:
    """The thesis target file with its facts measured (independently, by integration) on
    ``truth_robot`` and the FREE parameters' priors (the first start) off the truth by ``perturb``."""
    d = thesis_data()
    sets = thesis_sets()
    T1, th1, _ = period_and_turning(truth_robot, sets["C1"], 2.895)
    T2, th2, _ = period_and_turning(truth_robot, sets["C2"], th1)
    y0 = float(truth_robot.swing_foot(sets["C1"].q(2.895))[1])
    y1 = float(truth_robot.swing_foot(sets["C2"].q(th2))[1])
    measured = {"T1": T1, "C1 turning point": th1, "C2 turning point": th2, "gait period T1 + T2": T1 + T2,
                "foot on ground at C1 start": y0, "foot on ground at C2 touchdown": y1}
    targets = []
    for t in d["target"]:
        if t["name"] in measured:
            t = dict(t, value=measured[t["name"]])
            t.pop("intersection", None)
            t.pop("rel_tolerance", None)
            t["tolerance"] = 1e-3 * abs(measured[t["name"]]) if t["kind"] != "foot_height" else 1e-4
            targets.append(t)
    d["target"] = targets
    for p in d["parameter"]:
        if p["name"] in TRUTH:
            if p["name"] in FREE:
                p["prior"] = TRUTH[p["name"]] * (1 + perturb[p["name"]])
                p["prior_sigma"] = 10 * p["prior"]  # a weak prior: the facts decide
                p["bounds"] = [0.5 * TRUTH[p["name"]], min(1.5 * TRUTH[p["name"]], 0.98 if p["kind"] == "com" else 99)]
    d["fit"] = {"starts": 1, "seed": 0, "max_nfev": 40, "spread": 0.5, "diff_step": 1e-6}
    return d


def fixed_at_truth(d: dict) -> dict:
    for p in d["parameter"]:
        if p["name"] in TRUTH and p["name"] not in FREE:
            for k in ("prior_sigma", "bounds"):
                p.pop(k, None)
            p["prior"] = TRUTH[p["name"]]
            p["fixed"] = True
    return d


@pytest.fixture(scope="module")
def truth():
    base = load_problem(TARGETS)
    order = [p.name for p in base.free]
    return params_from_values(base, np.array([TRUTH[n] for n in order]))


def test_fit_recovers_a_known_robot(truth):
    robot = sq.Robot(truth)
    perturb = dict(l_thigh=0.06, l_platform=-0.05, com_thigh=-0.06, m_platform=0.15)
    d = fixed_at_truth(synthetic_data(robot, perturb))
    problem = problem_from_dict(d, source="synthetic")
    assert [p.name for p in problem.free] == list(FREE)
    start = np.array([p.prior for p in problem.free])
    seen = []
    res = fit(problem, progress=lambda f, m: seen.append((f, m)))
    want = np.array([TRUTH[n] for n in FREE])
    assert np.max(np.abs(start - want) / want) > 0.04  # it really started away from the truth
    np.testing.assert_allclose(res.values, want, rtol=2e-3)
    assert res.evaluation.ok
    assert [f for f, _ in seen] == [0.5, 1.0] and seen[0][1].startswith("start 1 of 1")
    assert seen[-1][1].startswith("polishing") and f"best {res.cost:.6g}" in seen[-1][1]
    assert not res.cancelled


def test_identifiability_flags_the_mass_scale():
    problem = load_problem(TARGETS)
    shipped = load_params(SHIPPED)
    ident = identifiability(problem, values_from_params(problem, shipped))
    assert ident.mass_scale_free
    assert "mass scale: free" in ident.text()
    assert len(ident.free_directions) >= len(problem.free) - 6  # 6 facts cannot fix 11 parameters
    # independently: scaling every mass by 1.5 leaves C1's period within a tenth of its tolerance
    import dataclasses

    heavy = dataclasses.replace(shipped, m=shipped.m * 1.5, Iy=shipped.Iy * 1.5)
    cs = thesis_sets()["C1"]
    Ta, _, _ = period_and_turning(sq.Robot(shipped), cs, 2.895)
    Tb, _, _ = period_and_turning(sq.Robot(heavy), cs, 2.895)
    assert abs(Ta - Tb) < 0.1 * 0.002 * 2.0668


def test_identifiability_sees_the_mass_scale_once_a_fact_fixes_it():
    d = thesis_data()
    for t in d["target"]:
        if t["kind"] == "total_mass":
            t.update(role="fact", tolerance=0.01, sigma=0.001)  # a weighed robot: 6.5 +- 0.01 kg
    problem = problem_from_dict(d)
    ident = identifiability(problem, values_from_params(problem, load_params(SHIPPED)))
    assert not ident.mass_scale_free


def test_evaluate_reports_missing_motion_without_raising(truth):
    problem = load_problem(TARGETS)
    import dataclasses

    flat = dataclasses.replace(truth, s=truth.s * 0 + truth.l * 0.02)  # COMs far from the balance point
    ev = evaluate(problem, flat)
    assert not ev.ok
    assert any("turn" in t.note for t in ev.targets)


# --- the target-file loader -------------------------------------------------------------------------------


def _mutate(fn) -> dict:
    d = copy.deepcopy(thesis_data())
    fn(d)
    return d


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d["parameter"][0].pop("reason"), r"parameter\[0\] \(l_shin\)\.reason: expected a non-empty string"),
        (lambda d: d["parameter"][0].update(kind="width"),
         r"kind: expected one of \['length', 'com', 'mass', 'gyration'\], found 'width'"),
        (lambda d: d["parameter"][0].update(prior=0.5),
         r"prior: expected a prior strictly inside bounds \[0.08, 0.35\], found 0.5"),
        (lambda d: d["parameter"][0].update(links=[1]), r"link 5's length: expected exactly one parameter, found 0"),
        (lambda d: d["parameter"][1].update(links=[1, 2, 4]),
         r"link 1's length: expected exactly one parameter, found 2"),
        (lambda d: d["parameter"][0].update(links=[0, 6]), r"links: expected link numbers 1..5, found \[0, 6\]"),
        (lambda d: d["parameter"][3].update(bounds=[-0.1, 0.9]), r"bounds: expected bounds inside the physical range"),
        (lambda d: d["parameter"][0].update(prior_sigma=0.0), r"prior_sigma: expected a number > 0, found 0.0"),
        (lambda d: d["target"][0].update(motion="C3"),
         r"target\[0\] \(T1\)\.motion: unknown motion 'C3'; expected one of \['C1', 'C2'\]"),
        (lambda d: d["target"][0].pop("rel_tolerance"), r"expected a 'tolerance' or 'rel_tolerance'"),
        (lambda d: d["target"][0].update(kind="speed"), r"kind: expected one of \['period', 'turning'"),
        (lambda d: d["target"][1].update(intersection=["C1", "C9"]), r"intersection: expected two set names"),
        (lambda d: d["target"][0].update(value="2.0668"), r"value: expected a finite number, found '2.0668'"),
        (lambda d: d["motions"]["C1"].update(after="C2"), r"motions\.C1: expected exactly one of theta0"),
        (lambda d: (d["motions"]["C1"].pop("theta0"), d["motions"]["C1"].update(after="C2")), r"cycle"),
        (lambda d: d["motions"]["C2"].update(set="C7"),
         r"motions\.C2\.set: expected one of \['C1', 'C2'\], found 'C7'"),
        (lambda d: d["sets"]["C1"].update(phi0=[0.5, 2.2]), r"sets\.C1\.phi0: expected 4 entries, found 2"),
        (lambda d: d["robot"].update(Ia=[1e-5]), r"robot\.Ia: expected 4 entries, found 1"),
        (lambda d: d["fit"].update(starts=0), r"fit\.starts: expected an integer in 1..1000, found 0"),
        (lambda d: d.pop("target"), r"target: expected an array of tables"),
    ],
)
def test_loader_rejects_bad_files(mutate, match):
    with pytest.raises(IdentifyError, match=match):
        problem_from_dict(_mutate(mutate), source="bad.toml")


def test_loader_rejects_unreadable_and_non_toml(tmp_path):
    with pytest.raises(IdentifyError, match=r"cannot read target file"):
        load_problem(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nname = 1")
    with pytest.raises(IdentifyError, match=r"bad.toml: not valid TOML"):
        load_problem(bad)
    with pytest.raises(sq.SemiQuadError):  # the root exception catches it too
        load_problem(bad)


def test_loader_reads_the_thesis_file():
    problem = load_problem(TARGETS)
    assert len(problem.free) == 11
    names = {t.name: t for t in problem.targets}
    assert names["C1 turning point"].value == pytest.approx(intersection_theta(), abs=1e-9)
    assert names["T1"].tolerance == pytest.approx(0.002 * 2.0668)
    assert all(p.reason for p in problem.parameters) and all(t.reason for t in problem.targets)


# --- the CLI ------------------------------------------------------------------------------------------------


def _reported_tolerance() -> float:
    m = re.search(r"Reproduction tolerance: .* to ([0-9.e+-]+) \(relative\)", SHIPPED.read_text())
    assert m, "the shipped file reports no reproduction tolerance"
    return float(m.group(1))


def _cli_values(tmp_path, capsys, *extra: str):
    from semiquad.cli import main

    out = tmp_path / "robot.toml"
    rc = main(["identify", str(TARGETS), "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 0
    assert "start 1 of" in err and "best" in err
    problem = load_problem(TARGETS)
    return values_from_params(problem, load_params(out)), values_from_params(problem, load_params(SHIPPED)), out


def test_cli_reproduces_the_shipped_file_from_its_values(tmp_path, capsys):
    got, want, out = _cli_values(tmp_path, capsys, "--starts", "1", "--max-nfev", "20", "--polish-nfev", "0",
                                 "--start-from", str(SHIPPED))
    np.testing.assert_allclose(got, want, rtol=_reported_tolerance())
    p, q = load_params(out), load_params(SHIPPED)
    for k in ("q_min", "q_max", "dq_max", "tau_max"):
        np.testing.assert_array_equal(getattr(p.limits, k), getattr(q.limits, k))


@pytest.mark.skipif(not os.environ.get("SEMIQUAD_SLOW"), reason="full identification (~1 min); set SEMIQUAD_SLOW=1")
def test_cli_full_run_reproduces_the_shipped_file(tmp_path, capsys):
    got, want, _ = _cli_values(tmp_path, capsys)
    np.testing.assert_allclose(got, want, rtol=_reported_tolerance())
