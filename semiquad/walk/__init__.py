"""Stage 4, walking on the 7-DOF model: single supports, switches, impacts, double supports.

Read in this order (each module imports only the ones before it):

- :mod:`~semiquad.walk.stance`: the stance chain's pinned coordinates (eq. 29) for either foot.
- :mod:`~semiquad.walk.impact`: rigid impact at touchdown; :mod:`~semiquad.walk.double_support.controller`: the
  closed-chain double support (:mod:`~semiquad.walk.double_support.force_distribution`: its reactions and torques,
  the cone QP on DAQP; :mod:`~semiquad.walk.double_support.kernel`: the same control step compiled).
- :mod:`~semiquad.walk.contact_solve`: the compiled one-state contact solve of the inner loops.
- :mod:`~semiquad.walk.cycle`: the gait cycle (steps, stances, orbits, start poses).
- :mod:`~semiquad.walk.hybrid_controller`: one transverse controller for the whole cycle (the
  switching surfaces as jump maps of x_perp).
- :mod:`~semiquad.walk.plan`: :func:`design_walk`, the walk's plan (cycle + controllers).
- :mod:`~semiquad.walk.plant`: the :class:`Plant` protocol a walk runs on and what its phases report;
  :mod:`~semiquad.walk.phases`: the phases of a step as objects (segments, touchdown, impact with
  the double support's plan, double support); :mod:`~semiquad.walk.driver`: :func:`run_walk`, the one
  walk loop of every plant.
- :mod:`~semiquad.walk.single_support`, :mod:`~semiquad.walk.model_plant`: the own 7-DOF model as a
  plant; :mod:`~semiquad.walk.simulate`: :func:`simulate_walk` on it (the transverse controllers run
  through :mod:`semiquad.control.gain_schedule`). MuJoCo's plant is :mod:`semiquad.engine.mujoco_walk`.
- :mod:`~semiquad.walk.records`: what a walk returns on any plant; :mod:`~semiquad.walk.step_map`: the
  step-to-step map and its multipliers.
"""

from semiquad.walk.cycle import GaitCycle, WalkError, gait_cycle, holdable_start
from semiquad.walk.driver import run_walk
from semiquad.walk.hybrid_controller import HybridGaitController, design_hybrid_controller
from semiquad.walk.model_plant import ModelPlant
from semiquad.walk.plan import WalkPlan, design_walk
from semiquad.walk.plant import Plant
from semiquad.walk.records import StepRecord, WalkResult
from semiquad.walk.simulate import check_start, lifting_offset, simulate_walk, walk_from
from semiquad.walk.stance import stance_coordinates
from semiquad.walk.step_map import ReturnMap, return_map, return_map_multipliers

__all__ = [
    "GaitCycle",
    "HybridGaitController",
    "ModelPlant",
    "Plant",
    "ReturnMap",
    "StepRecord",
    "WalkError",
    "WalkPlan",
    "WalkResult",
    "check_start",
    "design_hybrid_controller",
    "design_walk",
    "gait_cycle",
    "holdable_start",
    "lifting_offset",
    "return_map",
    "return_map_multipliers",
    "run_walk",
    "simulate_walk",
    "stance_coordinates",
    "walk_from",
]
