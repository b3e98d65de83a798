"""What a walk on a measured plant estimates and compensates (MuJoCo, or a real robot's sensors).

None of it runs on the own model, whose controller reads the exact state:

- :mod:`~semiquad.estimation.state_estimator`: :class:`StateEstimator`, a model-based Kalman filter of
  X, dX from noisy, possibly delayed measurements;
- :mod:`~semiquad.estimation.noisy_speed`: the bias that velocity noise puts on dtheta^2, taken off;
- :mod:`~semiquad.estimation.disturbance_observer`: :class:`SupportObserver`, the torque that cancels
  the y'' the model leaves on a mismatched robot;
- :mod:`~semiquad.estimation.missed_landing`: :class:`MissedLanding`, a swing foot that turned back
  above the ground reaches down.
"""

from semiquad.estimation.disturbance_observer import SupportObserver
from semiquad.estimation.missed_landing import MissedLanding
from semiquad.estimation.state_estimator import StateEstimator

__all__ = ["MissedLanding", "StateEstimator", "SupportObserver"]
