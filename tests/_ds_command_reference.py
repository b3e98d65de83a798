"""The double-support command as it was before its compiled form (issue 15), frozen: the reference
evaluated in numpy (ReconfigurationPlan.reference), the tracking error and commanded acceleration in
numpy, the compiled distribution up to the QP, DAQP, and where the torque leaves the motors' limits
the whole numpy distribution with the limits, then the clip. The reference that
semiquad.walk.double_support.controller.DoubleSupportController.command must reproduce (tests/test_ds_command.py)."""

from __future__ import annotations

import math

import numpy as np

from semiquad.walk.double_support.force_distribution import DoubleSupportCommand, cone_qp, distribute
from semiquad.walk.double_support.kernel import kernel


def reference_command(ctrl, t, X, dX):
    """(the command, its branch): 'free' (cone margin met), 'qp' (the cone rows' QP), 'limited' (the
    numpy distribution with the torque limits)."""
    X = np.asarray(X, dtype=float)
    dX = np.asarray(dX, dtype=float)
    Xr, dXr, ddXr = ctrl.plan.reference(t)
    e = Xr - X
    e[2:] = [math.remainder(v, 2 * math.pi) for v in e[2:].tolist()]
    ddXc = ddXr + ctrl.kd * (dXr - dX) + ctrl.kp * e
    k = kernel(ctrl.model)
    st, out, qp = k.distribute(X, dX, ddXc, float(ctrl.mu), float(ctrl.margin))
    if st == 1:
        x = cone_qp(*qp)
        out = k.finish(x[:3], float(x[3]))
    cmd = DoubleSupportCommand(out[:4], out[4:6], out[6:8], float(out[15]), float(out[16]), st == 1)
    tau = ctrl.tau_max
    if tau is None or all(abs(a) <= b for a, b in zip(out[:4].tolist(), tau.tolist())):
        return cmd, ("qp" if st == 1 else "free")
    cmd = distribute(ctrl.model, X, dX, ddXc, mu=ctrl.mu, margin=ctrl.margin, compiled=False, tau_max=tau)[0]
    if not all(abs(a) <= b for a, b in zip(cmd.u.tolist(), tau.tolist())):
        cmd = cmd._replace(u=np.clip(cmd.u, -tau, tau))
    return cmd, "limited"
