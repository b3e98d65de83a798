"""What the walk's controller is given each control sample: the plant's sensors, possibly late and filtered.

:class:`Sensors` takes the measurement (:meth:`MujocoPlant.measure`: X, dX with optional white
noise, the feet's contact forces), hands the controller the previous sample's with ``delay``, and
with a :class:`~semiquad.estimation.state_estimator.StateEstimator` replaces X, dX by its estimate (the
delay compensated by the model). The contact forces are passed on as measured.

Units: t [s], lengths [m], angles [rad], torques [N m].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from semiquad.engine.mujoco_plant import Measurement, MujocoPlant
from semiquad.estimation.state_estimator import StateEstimator
from semiquad.model.floating import Contact
from semiquad.walk.landing import AimDirection

NOISY_LANDING_DEPTH = 1e-3  # [m]: the landing aim the CLI designs a walk on noisy sensors with (the estimate on)
# straight down: measured at noise 1e-3 rad with the estimate, 20 steps on 9 of 12 seeds (the knee aim:
# 4 of 6; no aim: 3, 13 and 1 steps on 3 seeds; docs/mujoco.md)
NOISY_LANDING_DIRECTION: AimDirection = "vertical"


def noisy_landing(noise: float, estimate: bool | None, depth: float | None,
                  direction: AimDirection | None) -> tuple[float, AimDirection]:
    """The landing aim (depth [m], direction) a walk is designed with where the caller left them None:
    NOISY_LANDING_* for noisy sensors read through the state estimate (``estimate`` not False),
    else the gait's own touchdown (0, 'knee')."""
    noisy = noise > 0 and estimate is not False
    return (depth if depth is not None else (NOISY_LANDING_DEPTH if noisy else 0.0),
            direction or (NOISY_LANDING_DIRECTION if noisy else "knee"))


class Sensors:
    """The controller's view of the plant (module doc); :meth:`sample` once per control period, then
    :meth:`applied` with the torques the plant applied over it."""

    def __init__(self, plant: MujocoPlant, rng: np.random.Generator, noise: float, velocity_noise: float,
                 delay: bool, estimator: StateEstimator | None, first: Measurement):
        self.plant, self.rng, self.noise, self.velocity_noise = plant, rng, noise, velocity_noise
        self.delay, self.estimator = delay, estimator
        self.prev = first
        self.torques: list[NDArray[np.float64] | None] = [None, None]  # applied over the last two periods
        self._zero = np.zeros(4)  # the torque before any was applied (never written)

    def sample(self, contact: Contact) -> tuple[Measurement, Measurement]:
        """(now, seen): the sensors at this instant, and what the controller is given; ``contact``:
        the contact mode of the estimator's model ('hind', 'front', 'double')."""
        now = self.plant.measure(self.rng, self.noise, self.velocity_noise)
        seen = self.prev if self.delay else now
        self.prev = now
        est = self.estimator
        if est is None:
            return now, seen
        zero = self._zero
        t0, t1 = (u if u is not None else zero for u in self.torques)
        if self.delay:  # seen is the previous instant's: t0 led to it, t1 has acted since
            # the first two seen measurements are both of t = 0: no prediction between them, and none
            # ahead before a torque has acted
            X, dX = est.update(seen.X, seen.dX, t0, contact, ahead=None if self.torques[1] is None else t1,
                               predict=self.torques[0] is not None)
        else:
            X, dX = est.update(seen.X, seen.dX, t1, contact)
        return now, seen._replace(X=X, dX=dX)

    def since(self) -> NDArray[np.float64]:
        """The joint torques (4,) [N m] the plant applied from the previous seen instant to this one
        (with the estimator the seen instant is the present one, its delay compensated)."""
        u = self.torques[0] if self.delay and self.estimator is None else self.torques[1]
        return self._zero if u is None else u

    def applied(self, u: NDArray[np.float64]) -> None:
        """Record the torques (4,) [N m] the plant applied over this control period."""
        self.torques = [self.torques[1], u]
