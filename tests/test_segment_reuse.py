"""Reused gait segments (semiquad.vhc.segment_reuse) equal a fresh computation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from semiquad.model.robot import Robot
from semiquad.model.symmetry import is_front_back_symmetric
from semiquad.vhc.constraints import linear_constraints
from semiquad.vhc.gait import GaitResult, compute_gait, thesis_balanced_gait
from semiquad.vhc.segment_reuse import SegmentCache

SAMPLES = 81
PROFILE_FIELDS = ("t", "theta", "dtheta", "ddtheta", "q", "dq", "ddq", "tau", "unactuated_residual", "F",
                  "friction_ratio", "swing_foot", "swing_foot_velocity", "com")


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load()


def assert_same(a: GaitResult, b: GaitResult, *, rtol: float = 1e-6, atol: float = 1e-8) -> None:
    """Every sample of every segment, the coefficients, the checks and the step figures agree (to
    1e-8 of each quantity's largest value: near a rest end the closed form's splines, O(step^4),
    leave ~1e-9 rad/s between two starts 1e-15 rad apart)."""
    assert len(a.segments) == len(b.segments)
    for sa, sb in zip(a.segments, b.segments):
        assert sa.segment == sb.segment and sa.constraints == sb.constraints and sa.model == sb.model
        assert sa.swing.end == sb.swing.end and sa.swing.direction == sb.swing.direction
        for f in ("theta0", "dtheta0", "theta_end", "duration", ):
            assert getattr(sa.swing, f) == pytest.approx(getattr(sb.swing, f), rel=rtol, abs=atol), f
        for f in PROFILE_FIELDS:
            x, y = getattr(sa.profile, f), getattr(sb.profile, f)
            scale = max(1.0, float(np.max(np.abs(y))))
            np.testing.assert_allclose(x, y, rtol=rtol, atol=atol * scale, err_msg=f"{sa.label}: {f}")
        for f in ("alpha", "beta", "gamma"):
            x, y = getattr(sa.swing.coefficients, f), getattr(sb.swing.coefficients, f)
            np.testing.assert_allclose(x, y, rtol=rtol, atol=atol, err_msg=f"{sa.label}: {f}")
        assert sa.t_start == pytest.approx(sb.t_start, rel=rtol, abs=atol)
    assert [c.name for c in a.report.checks] == [c.name for c in b.report.checks]
    assert [c.ok for c in a.report.checks] == [c.ok for c in b.report.checks]
    np.testing.assert_allclose([c.margin for c in a.report.checks], [c.margin for c in b.report.checks],
                               rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(a.step_lengths, b.step_lengths, rtol=rtol, atol=atol)
    np.testing.assert_allclose(a.reconfigurations, b.reconfigurations, rtol=rtol, atol=1e-8)


def test_mirrored_segments_of_the_thesis_gait_are_the_front_step_run_backwards(robot):
    assert is_front_back_symmetric(robot.params)
    gait = thesis_balanced_gait()
    cache = SegmentCache()
    reused = compute_gait(robot, gait, samples=SAMPLES, cache=cache)
    assert (cache.misses, cache.mirrored, cache.hits) == (2, 2, 0)  # C2m and C1m mapped, not solved
    assert_same(reused, compute_gait(robot, gait, samples=SAMPLES))
    assert reused.period == pytest.approx(4.78, abs=0.01)  # thesis section 4.2.3


def test_an_edit_of_one_set_recomputes_only_what_depends_on_it(robot):
    gait = thesis_balanced_gait()
    cache = SegmentCache()
    compute_gait(robot, gait, samples=SAMPLES, cache=cache)
    c2 = gait.sets["C2"].definition
    edited = dataclasses.replace(gait, sets={**gait.sets, "C2": linear_constraints(
        c2["theta0"], np.add(c2["phi0"], [0.01, 0, 0, 0]), c2["thetap"], c2["phip"], name="C2")})
    cache.hits = cache.misses = cache.mirrored = 0
    got = compute_gait(robot, edited, samples=SAMPLES, cache=cache)
    # C1 (same start) reused, C2 solved, C2m mirrored from it, C1m from the cache (same start as before)
    assert (cache.hits, cache.misses, cache.mirrored) == (2, 1, 1)
    assert_same(got, compute_gait(robot, edited, samples=SAMPLES))
    cache.hits = cache.misses = cache.mirrored = 0
    again = compute_gait(robot, dataclasses.replace(edited, mu=0.3), samples=SAMPLES, cache=cache)
    assert (cache.hits, cache.misses, cache.mirrored) == (4, 0, 0)
    assert_same(again, compute_gait(robot, dataclasses.replace(edited, mu=0.3), samples=SAMPLES))


def test_no_mirror_reuse_on_an_asymmetric_robot(robot):
    heavier_shin = np.array(robot.params.m) * [1.02, 1.0, 1.0, 1.0, 1.0]
    params = dataclasses.replace(robot.params, m=heavier_shin)
    lopsided = Robot(params)
    assert not is_front_back_symmetric(params)
    gait = thesis_balanced_gait()
    cache = SegmentCache()
    got = compute_gait(lopsided, gait, samples=SAMPLES, cache=cache)
    assert (cache.misses, cache.mirrored) == (4, 0)
    assert_same(got, compute_gait(lopsided, gait, samples=SAMPLES))


def test_a_start_with_speed_is_not_mirrored(robot):
    """A mirrored segment reuses a front one only when that one went from rest to rest."""
    gait = thesis_balanced_gait()
    segs = list(gait.segments)
    segs[0] = dataclasses.replace(segs[0], start_dtheta=0.05)
    moving = dataclasses.replace(gait, segments=tuple(segs))
    cache = SegmentCache()
    got = compute_gait(robot, moving, samples=SAMPLES, cache=cache)
    assert (cache.misses, cache.mirrored) == (3, 1)  # C2 went from rest to rest, C1 did not
    assert_same(got, compute_gait(robot, moving, samples=SAMPLES))


def test_the_numpy_fallback_gives_the_same_gait(robot):
    """compute_gait on the generated numpy code (no C compiler) against the compiled kernels, with the
    segment cache as the studio runs it: the same motion, profiles and checks."""
    if robot.compiled is None:
        pytest.skip("no C compiler: both runs would use the numpy code")
    slow = Robot(robot.params, compiled=False)
    assert slow.compiled is None
    gait = thesis_balanced_gait()
    assert_same(compute_gait(slow, gait, samples=SAMPLES, cache=SegmentCache()),
                compute_gait(robot, gait, samples=SAMPLES, cache=SegmentCache()))


def test_the_counters_add_up_under_concurrent_calls():
    """Four threads counting 5000 each: 20000, no lost update (the counters are added under the lock)."""
    import threading

    from semiquad.vhc.segment_reuse import SegmentCache

    cache = SegmentCache()
    threads = [threading.Thread(target=lambda: [cache.count("hits") for _ in range(5000)]) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert (cache.hits, cache.mirrored, cache.misses) == (20000, 0, 0)
