"""The double-support controller's whole command in one compiled call (for the 1 kHz MuJoCo loop).

:meth:`~semiquad.walk.double_support.controller.DoubleSupportController.command` at 1 kHz spent ~28 us a
sample, most of it in the numpy and call overhead around the compiled distribution: the
reference's evaluation (:meth:`~semiquad.walk.double_support.reconfiguration.ReconfigurationPlan.reference`), the
tracking error and commanded acceleration, the argument copies and, in the torque-limited branch,
the whole numpy distribution. :class:`CompiledCommand` holds one controller's constants (gains,
limits, the plan's spline) in one array and runs the C of :mod:`semiquad.walk.double_support.command_c`: one
call per sample, two more where the QP (DAQP, :func:`~semiquad.walk.double_support.force_distribution.cone_qp`)
runs. The same arithmetic as ``DoubleSupportController.command_at(plan.reference(t), X, dX)``
except the reference's 3 x 4 by 4 x 7 product (BLAS's order of summation there, the plain one
here: round-off) and the torque-limited branch (the numpy one's LAPACK factorizations there, the
kernel's Householder QR here: round-off); ``tests/test_ds_command.py`` checks both.
Units: t [s], angles [rad], forces [N], torques [N m].
"""

from __future__ import annotations

import ctypes
import threading

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.walk.double_support.command_c import CFG, QP, S
from semiquad.walk.double_support.force_distribution import DoubleSupportCommand, cone_qp
from semiquad.walk.double_support.kernel import DSKernel, qp_data
from semiquad.walk.double_support.reconfiguration import ReconfigurationPlan

_X, _DX, _T, _OUT, _A, _QP = S["X"], S["DX"], S["T"], S["OUT"], S["A"], S["QP"]


def controller_constants(
    kern: DSKernel, plan: ReconfigurationPlan, kp: float, kd: float, mu: float, margin: float,
    tau_max: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """The C command's constants of one controller (layout CFG of :mod:`semiquad.walk.double_support.command_c`)."""
    knots, coeffs = plan.spline_pieces()
    n = len(knots)
    cfg = np.zeros(CFG["KNOTS"] + n + coeffs.size)
    cfg[[CFG[k] for k in ("DURATION", "KP", "KD", "MU", "MARGIN")]] = plan.duration, kp, kd, mu, margin
    if tau_max is not None:
        cfg[CFG["HAS_TAU"]] = 1.0
        cfg[CFG["TAU"]:CFG["TAU"] + 4] = tau_max
    cfg[CFG["N"]] = n
    cfg[CFG["OFFS"]:CFG["OFFS"] + 4] = kern.offsets
    cfg[CFG["GOAL"]:CFG["GOAL"] + 7] = plan.X_goal
    cfg[CFG["KNOTS"]:CFG["KNOTS"] + n] = knots
    cfg[CFG["KNOTS"] + n:] = coeffs.ravel()
    return cfg


class CompiledCommand:
    """One controller's command (:meth:`__call__`) and reference (:meth:`reference`) in C (thread-safe)."""

    def __init__(
        self, kern: DSKernel, plan: ReconfigurationPlan, *, kp: float, kd: float, mu: float, margin: float,
        tau_max: NDArray[np.float64] | None,
    ):
        self._cfg = controller_constants(kern, plan, kp, kd, mu, margin, tau_max)
        self._cfg_ptr = ctypes.c_void_p(self._cfg.ctypes.data)
        self._terms, self._params, self._nterms = kern.terms, kern.params, kern.nterms
        self._cmd, self._qp, self._ref = kern.command, kern.command_qp, kern.reference
        self._local = threading.local()

    def _scratch(self) -> tuple[NDArray[np.float64], ctypes.c_void_p]:
        b = getattr(self._local, "s", None)
        if b is None:
            s = np.zeros(S["TERMS"] + self._nterms)
            b = self._local.s = (s, ctypes.c_void_p(s.ctypes.data))
        return b

    def __call__(self, t: float, X: npt.ArrayLike, dX: npt.ArrayLike) -> DoubleSupportCommand | None:
        """The command at (t, X, dX), or None where the C declines (an infinite angle error: the
        caller's Python path raises as before)."""
        s, ptr = self._scratch()
        s[_X:_DX] = X
        s[_DX:_T] = dX
        s[_T] = t
        st = self._cmd(self._terms, self._params, self._cfg_ptr, ptr)
        rows = 4
        while st == 1 or st == 2:  # the QP: the cone rows (1), or with the torque rows (2)
            if st == 2:
                rows = 12
            x = cone_qp(*qp_data(s[_QP:_QP + QP["D"] + rows], rows))
            s[_A:_A + 4] = x
            st = self._qp(self._cfg_ptr, ptr, rows)
        if st < 0:
            if st == -1:
                raise np.linalg.LinAlgError("the double-support distribution met a singular factorization")
            return None
        out = s[_OUT:_OUT + 17].copy()
        return DoubleSupportCommand(out[:4], out[4:6], out[6:8], out.item(15), out.item(16), st == 3)

    def reference(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """X_r, dX_r, ddX_r at t (7,) each, as the C command evaluates them."""
        r = np.empty(21)
        self._ref(self._cfg_ptr, float(t), ctypes.c_void_p(r.ctypes.data))
        return r[:7], r[7:14], r[14:]
