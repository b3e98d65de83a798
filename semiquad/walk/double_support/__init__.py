"""The double support: both feet on the ground, from the touchdown pose to the next step's start.

Read in this order (each module imports only the ones before it):

- :mod:`~semiquad.walk.double_support.closed_chain`: the closed kinematic chain (both feet held),
  projection onto it; :class:`~semiquad.walk.double_support.closed_chain.DoubleSupportError`.
- :mod:`~semiquad.walk.double_support.reconfiguration`: a closed-chain reference from a start to a
  goal pose (the straight path and its time law).
- :mod:`~semiquad.walk.double_support.force_distribution`: the reactions and torques of a commanded
  acceleration, the friction-cone QP on DAQP.
- :mod:`~semiquad.walk.double_support.lead_in`, :mod:`~semiquad.walk.double_support.feasible_reference`:
  :func:`~semiquad.walk.double_support.feasible_reference.plan_feasible_reconfiguration`, the
  planner: a reference whose forces the feet can carry and that keeps the joints off the ground
  (SLSQP on a lead-in correction).
- :mod:`~semiquad.walk.double_support.command`, :mod:`~semiquad.walk.double_support.command_c`,
  :mod:`~semiquad.walk.double_support.distribute_c`, :mod:`~semiquad.walk.double_support.kernel`: one
  control step (computed torque on the closed chain, then the force distribution), in numpy and compiled.
- :mod:`~semiquad.walk.double_support.controller`: :class:`DoubleSupportController` and
  :func:`simulate_double_support` on the own model.
- :mod:`~semiquad.walk.double_support.lead_in_tracker`: the tracker that runs a measured plant's first
  tenth of a second after touchdown (MuJoCo), while the landed foot's load builds up.

The walk plans each double support once for every plant (:func:`semiquad.walk.phases.plan_double_support`).
"""
