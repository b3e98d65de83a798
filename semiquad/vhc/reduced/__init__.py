"""The reduced alpha-beta-gamma dynamics of a constraint set (thesis sections 1.2, 1.2.1, 4.2): entry point.

With q = Phi(theta) substituted into eq. (4), the unactuated first row gives eq. (12)

    alpha(theta) ddtheta + beta(theta) dtheta^2 + gamma(theta) = 0,
    alpha = e1' M(Phi) Phi',  beta = e1' (M(Phi) Phi'' + C(Phi, Phi') Phi'),  gamma = e1' G(Phi),

and the actuated rows give the nominal torques of eq. (13). Two independent ways to solve eq. (12):

* :func:`integrate`: time integration (scipy ``solve_ivp``) with the model evaluated exactly at every
  step, and terminal events (turning point, switching surface, touchdown, alpha = 0, joint range and
  speed limits).
* :class:`PhaseIntegrals` / :func:`half_swing`: the closed form of eqs. (21)-(22) for Y = dtheta^2,
  solved as the errata give it, Y(theta) = exp(-A(theta)) [Y0 + int_{theta0}^{theta} exp(A(s)) b(s) ds]
  with A(theta) = int_{theta0}^{theta} a, a = 2 beta / alpha, b = -2 gamma / alpha, and the time by the
  quadrature t = int dtheta / sqrt(Y). This is what the studio uses on every edit.

The general integral of eq. (20) is I = dtheta^2 - Y(theta; theta0, dtheta0) (:func:`general_integral`).
Units: theta [rad], dtheta [rad/s], t [s].

The package's parts: :mod:`~semiquad.vhc.reduced.coefficients` (alpha, beta, gamma and eq. 13's
torques along a set), :mod:`~semiquad.vhc.reduced.equilibria` (where gamma vanishes),
:mod:`~semiquad.vhc.reduced.phase_integrals` (eqs. 20-22 in closed form),
:mod:`~semiquad.vhc.reduced.swing` (the half swing from rest) and
:mod:`~semiquad.vhc.reduced.integration` (eq. 12 in time, with events).
"""

from semiquad.vhc.reduced.coefficients import Coefficients, ReducedDynamicsError, acceleration, coefficients
from semiquad.vhc.reduced.equilibria import Equilibrium, equilibria
from semiquad.vhc.reduced.integration import EventName, ReducedMotion, integrate
from semiquad.vhc.reduced.phase_integrals import PhaseIntegrals, general_integral
from semiquad.vhc.reduced.swing import HalfSwing, half_swing

__all__ = [
    "Coefficients",
    "Equilibrium",
    "EventName",
    "HalfSwing",
    "PhaseIntegrals",
    "ReducedDynamicsError",
    "ReducedMotion",
    "acceleration",
    "coefficients",
    "equilibria",
    "general_integral",
    "half_swing",
    "integrate",
]
