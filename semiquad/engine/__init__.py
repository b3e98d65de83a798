"""Stage 5, the walk in an independent physics engine (MuJoCo): above :mod:`semiquad.walk` in the chain.

- :mod:`~semiquad.engine.mujoco_plant`: the floating MJCF as a plant (torques in, sensors out).
- :mod:`~semiquad.engine.mujoco_walk`: :class:`MujocoWalkPlant`, the walk's plant in MuJoCo, and
  :func:`walk_mujoco`, the one walk loop (:func:`semiquad.walk.driver.run_walk`) on it.
- :mod:`~semiquad.engine.records`: what a MuJoCo walk is given beyond the plan (a push).
- :mod:`~semiquad.engine.start`: where it starts (the gait's first state on the plant's robot).
- :mod:`~semiquad.engine.robustness`: mismatched robots, pushes and rough ground, in a process pool.
"""

from semiquad.engine.mujoco_plant import EngineError, Measurement, MujocoPlant
from semiquad.engine.mujoco_walk import MujocoWalkPlant, walk_mujoco
from semiquad.engine.records import Push

__all__ = ["EngineError", "Measurement", "MujocoPlant", "MujocoWalkPlant", "Push", "walk_mujoco"]
