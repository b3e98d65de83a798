"""Closed-loop integration in pieces with an evaluation budget, so that a chattering start cannot stall a batch.

Used by :func:`semiquad.control.closed_loop.simulate_batch`: scipy's DOP853 stepped by hand a
quarter period at a time, ``cancel`` looked at between steps and progress reported between pieces
(:mod:`semiquad.progress`); the evaluation count is the solver's own ``nfev``. When a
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
from scipy.integrate import DOP853

from semiquad.control.controller import ClosedLoopError
from semiquad.progress import Progress, check_cancel, report


class Integrated(NamedTuple):
    """t (k,), y (2 n b, k) at the requested times, status (0 reached the end, -1 the integrator failed) and message."""

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    status: int
    message: str
    stalled_at: NDArray[np.float64]  # (b,) the time [s] at which each start stalled, inf if none
    stalled_from: NDArray[np.float64]  # (b,) the start of that piece [s]: frozen from there on


class _Piece(NamedTuple):
    t: NDArray[np.float64]
    y: NDArray[np.float64]  # (2 n b, k)
    end: NDArray[np.float64]  # the state at the piece's end
    status: int  # 0 reached the end, -1 the integrator failed
    message: str


def _piece(rhs, a: float, b: float, x: NDArray[np.float64], te: NDArray[np.float64], rtol: float, atol: float,
           budget: int, cancel: threading.Event | None) -> _Piece | float:
    """DOP853 on [a, b], one step at a time, with the values at ``te`` from each step's dense output;
    the time it stalled at [s] once it has spent ``budget`` evaluations. ``cancel`` is looked at
    between steps (raises :class:`semiquad.progress.Cancelled`)."""
    solver = DOP853(rhs, a, x, b, rtol=rtol, atol=atol)
    ys: list[NDArray[np.float64]] = []
    k = 0
    while solver.status == "running":
        if solver.nfev > budget:
            return float(solver.t)
        check_cancel(cancel, "the closed-loop run")
        message = solver.step()
        if solver.status == "failed":
            return _Piece(te[:k], np.array(ys).T.reshape(x.size, k), np.asarray(solver.y), -1, str(message))
        j = int(np.searchsorted(te, solver.t, side="right"))
        if j > k:
            dense = solver.dense_output()
            ys.extend(dense(float(tt)) for tt in te[k:j])
            k = j
    return _Piece(te[:k], np.array(ys).T.reshape(x.size, k), np.asarray(solver.y), 0, "the solver reached the end")


def integrate_in_pieces(rhs, T: float, piece: float, x0: NDArray[np.float64], t_eval: NDArray[np.float64],
                         rtol: float, atol: float, budget: int, stalled: NDArray[np.bool_],
                         progress: Progress | None, cancel: threading.Event | None) -> Integrated:
    """DOP853 over [0, T] in pieces of ``piece`` [s], each started from the last one's end state;
    ``t_eval`` (k,) the sample times, x0 (b, 2n), ``stalled`` (b,) the rhs's freeze mask (updated).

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
        sol = _piece(rhs, a, b, x, te, rtol, atol, budget, cancel)
        if isinstance(sol, float):
            before = stalled.copy()
            for i in np.flatnonzero(~before):
                stalled[:] = True
                stalled[i] = False
                alone = sol if nb == 1 else _piece(rhs, a, b, x, np.zeros(0), rtol, atol, budget, cancel)
                if isinstance(alone, float):
                    stalled_at[i] = alone
            stalled_from[np.isfinite(stalled_at) & ~before] = a
            stalled[:] = before | np.isfinite(stalled_at)
            # each live start fits the budget alone; together their step sizes add up at worst
            sol = _piece(rhs, a, b, x, te, rtol, atol, budget * nb, cancel)
            if isinstance(sol, float):  # not expected: report every live start as stalled rather than loop
                stalled_at[~stalled] = sol
                stalled_from[~stalled] = a
                stalled[:] = True
                sol = _piece(rhs, a, b, x, te, rtol, atol, budget, cancel)
                if isinstance(sol, float):
                    raise ClosedLoopError(f"a piece with every start frozen: expected it to finish within {budget} "
                                          f"evaluations, found it stalled at t = {sol:.3f} s")
        ts.append(sol.t)
        ys.append(sol.y)
        if sol.status != 0:
            return Integrated(np.concatenate(ts), np.concatenate(ys, axis=1), int(sol.status), str(sol.message),
                               stalled_at, stalled_from)
        x = sol.end
        report(progress, b / T, f"closed loop: {b:.2f} of {T:.2f} s")
    return Integrated(np.concatenate(ts), np.concatenate(ys, axis=1), 0, "the solver reached the end", stalled_at,
                      stalled_from)


__all__ = ["Integrated", "integrate_in_pieces"]
