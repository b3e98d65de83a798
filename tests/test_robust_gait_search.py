"""The research numbers of docs/mujoco.md (scripts/search_robust_gait.py): the gait families under
perfect tracking on the +-10 % robots, with the walk's measured tolerances (a 3 mm landing gap, a
2.5 mrad switch shortfall).

Research, not the library's contract: ``make test`` leaves these out (``pytest -m research`` or
``make test-all`` runs them), and the counts are bands around the measured ones (a tolerance change
in the library moves a count of 50 by one or two).
"""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from _support import ROOT

from semiquad.model.robot import Robot
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait

pytestmark = pytest.mark.research


def _script(name: str):
    """A research script of scripts/ as a module, loaded from its path (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


srg = _script("search_robust_gait")

ZONE_X = [3.002837, 0.792165, 2.229700, 0.416805, -0.298923, 0.390439, 2.795078, 0.063087, -0.053615, 0.018947,
          0.001939, 0.015697, 6.463873]


@pytest.fixture(scope="module")
def robot():
    return Robot.load()


def _passed(nominal, plants) -> int:
    return sum(srg.verdict(p, nominal).ok for p in plants)


def test_the_best_zone_design_passes_3_of_50_and_the_thesis_gait_none(robot):
    plants = srg.plants(robot, 50)
    zone = compute_gait(robot, srg.zone_gait(ZONE_X, robot))
    assert zone.report.ok, zone.report.text()
    assert 2 <= _passed(zone, plants) <= 5  # measured: 3
    # where the closed form stops on a plant (alpha vanishes), the verdict carries its diagnosis
    reasons = [srg.verdict(p, zone).reason for p in plants]
    assert any(": from theta = " in r and "alpha(theta) vanishes at theta = " in r for r in reasons)
    assert _passed(compute_gait(robot, thesis_balanced_gait()), plants) == 0


def test_the_centre_of_mass_decides_inertias_alone_leave_43_of_50(robot):
    """Only the inertias perturbed (the COM stays where it was): the thesis gait passes 43 of 50 (7 break
    the torque limit); only the masses, none. The plants' COM in the thesis gait's start pose lies
    9-11 mm (std over the 50) off the design's."""
    thesis = compute_gait(robot, thesis_balanced_gait())
    assert 40 <= _passed(thesis, srg.plants(robot, 50, only="Iy")) <= 46  # measured: 43
    assert _passed(thesis, srg.plants(robot, 50, only="m")) == 0
    q0 = thesis.segments[0].profile.q[0]
    x = np.array([p.com(q0)[0] for p in srg.plants(robot, 50)])
    assert 9e-3 < float(np.std(x)) < 11e-3


def test_a_com_correction_lifts_the_small_mismatch_but_not_the_large(robot):
    """docs/mujoco.md, "a COM correction": 22 of 50 at +-0.5 % (1 as designed; the shift exact on every
    robot), 3 of 50 at +-10 % (on 18 of them no shift is exact)."""
    cc = _script("com_corrected_gait")
    from semiquad.engine.robustness import draw_samples, perturbed_params
    from semiquad.vhc.ideal_tracking import ideal_tracking

    nominal = compute_gait(robot, thesis_balanced_gait())
    for size, want, inexact in ((0.005, 22, 0), (0.1, 3, 18)):
        n = bad = 0
        for s in draw_samples(50, size=size):
            plant = Robot(perturbed_params(robot.params, s))
            gait, res = cc.corrected(nominal, plant, robot, False)
            bad += res > 1e-9  # else the shift puts the COM and the swing foot where the design had them
            n += ideal_tracking(plant, gait, landing_tol=3e-3).ok
        assert abs(n - want) <= 2 and abs(bad - inexact) <= 2, (size, n, bad)
