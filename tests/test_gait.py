"""The thesis's balanced gait on the shipped robot: structure, timing, feasibility, files, export."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from scipy.io import loadmat

from semiquad.model.params import DEFAULT_ROBOT
from semiquad.vhc import reduced as rd
from semiquad.vhc.gait import (
    Gait,
    GaitError,
    Segment,
    compute_gait,
    thesis_balanced_gait,
    thesis_sets,
)
from semiquad.vhc.gaitfile import (
    DEFAULT_GAIT,
    GaitDocument,
    GaitFileError,
    dumps_gait,
    file_sha256,
    load_gait,
    loads_gait,
    resolve_robot_path,
    save_gait,
)
from semiquad.vhc.trajectory_export import motion_csv, motion_mat


@pytest.fixture(scope="module")
def result(semiquad_robot):
    return compute_gait(semiquad_robot, load_gait().gait)


def test_shipped_gait_is_the_thesis_gait_for_the_shipped_robot():
    doc = load_gait()
    assert resolve_robot_path(doc, DEFAULT_GAIT) == DEFAULT_ROBOT.resolve()
    assert doc.robot_sha256 == file_sha256(DEFAULT_ROBOT), "regenerate with scripts/make_thesis_gait.py"
    ref = thesis_balanced_gait()
    for name, cs in ref.sets.items():
        np.testing.assert_array_equal(doc.gait.sets[name].coeffs, cs.coeffs)
    assert doc.gait.segments == ref.segments


def test_gait_structure_and_timing(semiquad_robot, result):
    segs = result.segments
    assert [s.label for s in segs] == ["C1", "C2", "C2m", "C1m"]
    assert [s.model for s in segs] == ["front", "front", "mirror", "mirror"]
    # the hind step is the front step mirrored and run backwards: durations in reverse order
    np.testing.assert_allclose([s.swing.duration for s in segs[2:]], [s.swing.duration for s in segs[1::-1]], rtol=1e-7)
    # each segment independently by time integration
    for s in segs:
        m = rd.integrate(s.robot, s.constraints, s.swing.theta0, 0.0, stop_at=("turning",))
        assert abs(m.t[-1] - s.swing.duration) / m.t[-1] < 1e-6
        assert abs(m.theta[-1] - s.swing.theta_end) < 1e-6
    assert result.period == pytest.approx(sum(s.swing.duration for s in segs))
    assert segs[1].swing.theta0 == segs[0].swing.theta_end  # C2 starts where C1 turned
    assert segs[2].swing.theta0 == pytest.approx(np.pi - segs[1].swing.theta_end)


def test_step_lengths_and_world_poses(result):
    assert len(result.step_lengths) == 2
    assert result.step_lengths[0] > 0
    assert result.step_lengths[0] == pytest.approx(result.step_lengths[1], rel=1e-6)
    P0, k0 = result.world_points(0.0)
    Pend, kend = result.world_points(result.period)
    assert (k0, kend) == (0, 3)
    # each foot has advanced by its step (the final pose is the mirror image of the first one,
    # which the next double support phase reconfigures)
    assert Pend[-1, 0] - P0[-1, 0] == pytest.approx(result.step_lengths[0], abs=1e-9)
    assert Pend[0, 0] - P0[0, 0] == pytest.approx(result.step_lengths[1], abs=1e-9)
    # during the hind step the front foot stays where it touched down
    front_td = result.world_points(result.segments[1].t_start + result.segments[1].swing.duration - 1e-9)[0][-1]
    for t in np.linspace(result.segments[2].t_start + 1e-6, result.period, 7):
        P = result.world_points(t)[0]
        assert P[-1, 0] == pytest.approx(front_td[0], abs=1e-9)
        assert P[-1, 1] == 0.0  # the stance foot defines the ground
        assert abs(front_td[1]) < 3e-3  # the swing foot touched down on it (clearance checks the rest)


def test_feasibility_report_names_where(result):
    lines = result.report.text().splitlines()
    assert len(lines) == len(result.report.checks) > 20
    for c in result.report.checks:
        assert c.where.startswith("segment ")
        assert ("t = " in c.message) or c.name in ("continuity at switch", "touchdown velocity")
    contact = [c for c in result.report.checks if c.name == "contact"]
    assert all(c.ok for c in contact)
    sw = [c for c in result.report.checks if c.name == "continuity at switch"]
    assert len(sw) == 2 and all(c.margin > 0 for c in sw)


def test_unsolvable_segment_names_the_segment(semiquad_robot):
    g = thesis_balanced_gait()
    bad = Gait(g.sets, (Segment("C1", start_theta=2.6),), g.mu)
    with pytest.raises(rd.ReducedDynamicsError, match=r"segment 0 \(C1\)"):
        compute_gait(semiquad_robot, bad)


def test_gait_validation():
    sets = thesis_sets()
    with pytest.raises(GaitError, match="unknown constraint set 'C3'"):
        Gait(sets, (Segment("C3", start_theta=2.9),))
    with pytest.raises(GaitError, match="segment 0 needs a start_theta"):
        Gait(sets, (Segment("C1"),))
    with pytest.raises(GaitError, match="theta_switch"):
        Gait(sets, (Segment("C1", start_theta=2.9, until="theta"),))


def test_file_round_trip_exact(tmp_path):
    doc = load_gait()
    text = dumps_gait(doc)
    again = loads_gait(text)
    assert dumps_gait(again) == text
    for name in doc.gait.sets:
        np.testing.assert_array_equal(again.gait.sets[name].coeffs, doc.gait.sets[name].coeffs)
    p = tmp_path / "g.json"
    save_gait(again, p)
    assert p.read_text() == text
    assert not list(tmp_path.glob("*.tmp"))


def _mutate(f):
    d = json.loads(DEFAULT_GAIT.read_text())
    f(d)
    return json.dumps(d)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.update(schema_version=2), "newer schema"),
        (lambda d: d.update(schema="other"), "'schema' expected"),
        (lambda d: d.update(extra=1), "unknown field 'extra'"),
        (lambda d: d["sets"][0].update(theta0=d["sets"][0]["thetap"]), "must differ"),
        (lambda d: d["sets"][0]["coefficients"][1].__setitem__(0, 9.0), "do not match"),
        (lambda d: d["sets"][0].update(phi0=[0.1, 0.2]), "phip: expected 2 values"),
        (lambda d: d["sets"][1].update(name="C1"), "duplicate set name"),
        (lambda d: d["segments"][1].update(set="C9"), "unknown constraint set 'C9'"),
        (lambda d: d["segments"][0].update(mirrored="yes"), "'mirrored' expected true or false"),
        (lambda d: d.update(mu=-1), "friction coefficient"),
        (lambda d: d["robot"].update(links=4), "expected 4 coordinates"),
        (lambda d: d["sets"][0].update(kind="spline"), "'kind' expected"),
    ],
)
def test_invalid_files_raise_one_clear_error(mutate, match):
    with pytest.raises(GaitFileError, match=match):
        loads_gait(_mutate(mutate), source="bad.json")


def test_not_json():
    with pytest.raises(GaitFileError, match="bad.json: not valid JSON"):
        loads_gait("{nope", source="bad.json")
    with pytest.raises(GaitFileError, match="cannot read gait file"):
        load_gait("/nonexistent/gait.json")


def test_motion_export_csv_and_mat(result):
    text = motion_csv(result)
    header = text.splitlines()[0].split(",")
    assert header[:4] == ["t", "segment", "theta", "dtheta"] and header[-2:] == ["Fx", "Fy"]
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    assert table.shape[1] == len(header) == 4 + 5 + 5 + 4 + 2
    np.testing.assert_allclose(table[-1, 0], result.period)
    p = result.segments[2].profile
    rows = table[table[:, 1] == 2]
    np.testing.assert_array_equal(rows[:, 4:9], p.q)  # exact: 17 significant digits
    assert not any(cell in ("-0", "-0.0") for line in text.splitlines()[1:] for cell in line.split(","))
    m = loadmat(io.BytesIO(motion_mat(result)))
    np.testing.assert_allclose(m["Fy"].ravel(), table[:, -1])
    assert m["q"].shape == (table.shape[0], 5)
    assert float(m["period"].ravel()[0]) == pytest.approx(result.period)


def test_document_keeps_robot_reference():
    doc = GaitDocument(thesis_balanced_gait(), "x.toml", "abc")
    again = loads_gait(dumps_gait(doc))
    assert (again.robot_file, again.robot_sha256) == ("x.toml", "abc")


def test_a_step_that_ends_with_the_swing_foot_in_the_air_fails_its_landing(semiquad_robot):
    """C1 alone as a step: it ends at C1's turning point with the front foot 155 mm up, which the
    report names (before, the touchdown-velocity check passed it: the foot is at rest there). The
    thesis gait's steps end 0.002 and 0.005 mm below the ground."""
    from semiquad.vhc.feasibility import check_landing_height
    from semiquad.vhc.gait import Gait, Segment, compute_gait, thesis_balanced_gait

    g = thesis_balanced_gait()
    alone = Gait(g.sets, (Segment("C1", start_theta=2.895),), name="C1 alone")
    res = compute_gait(semiquad_robot, alone)
    bad = [c for c in res.report.failures if c.name == "landing height"]
    assert len(bad) == 1 and "155.36 mm from the ground" in bad[0].message and "a missed landing" in bad[0].message
    thesis = compute_gait(semiquad_robot, g)
    heights = [c for c in thesis.report.checks if c.name == "landing height"]
    assert len(heights) == 2 and all(c.ok for c in heights)
    assert not check_landing_height(-0.0021, where="x", theta=0.0, t=0.0).ok  # through the ground
    assert "below the ground" in check_landing_height(-0.0021, where="x", theta=0.0, t=0.0).message
