"""Closed-loop integration in pieces with an evaluation budget, so that a chattering start cannot stall a batch.

Used by :func:`semiquad.control.closed_loop.simulate_batch`: DOP853 (scipy) a quarter period at a
time, cancel looked at and progress reported between pieces (:mod:`semiquad.progress`). When a
piece spends its budget of right-hand-side evaluations, each live start is retried alone; the
ones that stall alone are frozen from the piece's start and reported, the rest go on. Why: under
the projection schedule the controller's phase jumps near the centre of the orbit's loop, a state
caught there chatters across the jump and DOP853's step falls to ~1e-9 s (measured on C2 from
dq2 + 1.5 rad/s). In a batch, one such start held every other start's step size down with it.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from semiquad.progress import Progress, check_cancel, report


class Integrated(NamedTuple):
    """t (k,), y (2 n b, k) at the requested times, solve_ivp's status and message."""

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    status: int
    message: str
    stalled_at: NDArray[np.float64]  # (b,) the time [s] at which each start stalled, inf if none
    stalled_from: NDArray[np.float64]  # (b,) the start of that piece [s]: frozen from there on


class _Stalled(Exception):
    """Raised by :func:`_counted` out of solve_ivp (and caught around it): the evaluation budget is
    spent; ``t``: the time of the last evaluation [s]."""

    def __init__(self, t: float):
        super().__init__(t)
        self.t = t


def _counted(rhs, budget: int):
    calls = [0]

    def f(t, x):
        calls[0] += 1
        if calls[0] > budget:
            raise _Stalled(float(t))
        return rhs(t, x)

    return f


def _piece(rhs, a: float, b: float, x: NDArray[np.float64], te: NDArray[np.float64], rtol: float, atol: float,
           budget: int):
    """solve_ivp on [a, b] within ``budget`` evaluations; the time it stalled at [s] when it did not fit."""
    try:
        return solve_ivp(_counted(rhs, budget), (a, b), x, method="DOP853", rtol=rtol, atol=atol, t_eval=te,
                         dense_output=te.size == 0 or te[-1] < b)
    except _Stalled as e:
        return e.t


def integrate_in_pieces(rhs, T: float, piece: float, x0: NDArray[np.float64], t_eval: NDArray[np.float64],
                         rtol: float, atol: float, budget: int, stalled: NDArray[np.bool_],
                         progress: Progress | None, cancel: threading.Event | None) -> Integrated:
    """solve_ivp over [0, T] in pieces of ``piece`` [s], each started from the last one's end state.

    x0 (b, 2n). A piece that spends ``budget`` evaluations is retried with one start alive at a time
    (the others frozen through ``stalled``, the rhs's mask); the starts that stall alone stay frozen
    from the piece's start on (reported at the time they stalled), and the piece is integrated again
    without them (budget x b).
    """
    nb = x0.shape[0]
    stalled_at = np.full(nb, np.inf)
    stalled_from = np.full(nb, np.inf)
    edges = np.append(np.arange(0.0, T, piece), T)
    ts, ys = [np.zeros(0)], [np.zeros((x0.size, 0))]
    x = x0.ravel()
    for a, b in zip(edges[:-1], edges[1:]):
        check_cancel(cancel, "the closed-loop run")
        a, b = float(a), float(b)
        te = t_eval[(t_eval >= a) & (t_eval <= b) if a == 0.0 else (t_eval > a) & (t_eval <= b)]
        sol = _piece(rhs, a, b, x, te, rtol, atol, budget)
        if isinstance(sol, float):
            before = stalled.copy()
            for i in np.flatnonzero(~before):
                stalled[:] = True
                stalled[i] = False
                alone = sol if nb == 1 else _piece(rhs, a, b, x, np.zeros(0), rtol, atol, budget)
                if isinstance(alone, float):
                    stalled_at[i] = alone
            stalled_from[np.isfinite(stalled_at) & ~before] = a
            stalled[:] = before | np.isfinite(stalled_at)
            # each live start fits the budget alone; together their step sizes add up at worst
            sol = _piece(rhs, a, b, x, te, rtol, atol, budget * nb)
            if isinstance(sol, float):  # not expected: report every live start as stalled rather than loop
                stalled_at[~stalled] = sol
                stalled_from[~stalled] = a
                stalled[:] = True
                sol = _piece(rhs, a, b, x, te, rtol, atol, budget)
                if isinstance(sol, float):
                    raise RuntimeError("a piece with every start frozen cannot stall")
        ts.append(sol.t)
        ys.append(sol.y)
        if sol.status != 0:
            return Integrated(np.concatenate(ts), np.concatenate(ys, axis=1), int(sol.status), str(sol.message),
                               stalled_at, stalled_from)
        x = sol.sol(b) if sol.sol is not None else sol.y[:, -1]
        report(progress, b / T, f"closed loop: {b:.2f} of {T:.2f} s")
    return Integrated(np.concatenate(ts), np.concatenate(ys, axis=1), 0, "the solver reached the end", stalled_at,
                      stalled_from)


__all__ = ["Integrated", "integrate_in_pieces"]
