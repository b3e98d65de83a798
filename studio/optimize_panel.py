"""The Optimise tab: step optimisation (thesis section 4.2.2) in the background, its best loads as a gait.

C1 is the design's first linear set (started from rest at its theta0); the criteria weights, the
step kind, the second set's form and the budget (generations, population, seed) are chosen here.
:func:`semiquad.synthesis.optimize.optimize_step` runs on a :class:`~studio.background.BackgroundTask` with a
progress bar and the best score; "Stop" keeps the best so far, and "Load" loads the result's gait
document as one undoable edit (refused cleanly, state untouched, when the studio cannot represent
it or no design could be built).
"""

from __future__ import annotations

from typing import Any, Literal

import viser

from semiquad.errors import SemiQuadError
from semiquad.synthesis import optimize
from semiquad.synthesis.step_problem import CRITERIA  # the library's list: every criterion it has
from semiquad.vhc.constraints import linear_constraints
from studio.background import BackgroundTask
from studio.host import PanelHost, on_click_run

STEP_KINDS: tuple[Literal["leap", "balanced"], ...] = ("leap", "balanced")
SECOND_SETS: tuple[Literal["linear", "cubic"], ...] = ("linear", "cubic")


class OptimizePanel:
    """The Optimise tab's handles and logic (see the module docstring)."""

    def __init__(self, studio: PanelHost, tab: Any):
        self.studio = studio
        self.result: optimize.StepResult | None = None
        gui = studio.server.gui
        with tab:
            gui.add_markdown("Optimise a step: C1 = the design's first set, then a switch to a free second set.")
            self.kind = gui.add_dropdown("step kind", STEP_KINDS, initial_value="leap")
            self.second = gui.add_dropdown("second set", SECOND_SETS, initial_value="linear")
            with gui.add_folder("criteria weights (0 = off)"):
                self.weights = {c: gui.add_number(c, 1.0 if c == "max_speed_sum" else 0.0, min=0.0, max=1000.0,
                                                  step=0.1)
                                for c in CRITERIA}
            self.step_length = gui.add_number("step length [m] (target; the cubic's end)", 0.0765, min=0.01,
                                              max=0.3, step=0.0005)
            self.maxiter = gui.add_slider("generations", min=1, max=200, step=1, initial_value=20)
            self.popsize = gui.add_slider("population (x parameters)", min=2, max=30, step=1, initial_value=8)
            self.seed = gui.add_number("seed", 0, min=0, max=2**32 - 1, step=1)
            self.start = gui.add_button("Optimise", icon=viser.Icon.PLAYER_PLAY)
            self.stop = gui.add_button("Stop (keep the best)", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.info = gui.add_markdown("no optimisation yet")
            self.load = gui.add_button("Load the result", icon=viser.Icon.DOWNLOAD, disabled=True)
        self.task = BackgroundTask("optimise", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.start.on_click(on_click_run(self.start_run))
        self.stop.on_click(lambda _e: self.task.cancel())
        self.load.on_click(on_click_run(self.load_result))

    def problem(self) -> optimize.StepProblem:
        """The step problem of the inputs (raises OptimizeError when ill-posed)."""
        design = self.studio.state.design
        criteria = {c: float(h.value) for c, h in self.weights.items() if float(h.value) > 0}
        if not criteria:
            raise optimize.OptimizeError("give at least one criterion a weight > 0")
        extra: dict[str, Any] = {}
        if design.sets:
            s = design.sets[0]
            extra = {"c1": linear_constraints(theta0=s.theta0, phi0=list(s.phi0), thetap=s.thetap,
                                             phip=list(s.phip), name="C1"),
                     "c1_theta0": s.theta0}
        L = float(self.step_length.value)
        return optimize.StepProblem(kind=self.kind.value, second=self.second.value, criteria=criteria,
                                    target_step_length=L if "step_length" in criteria else None,
                                    step_length=L if self.second.value == "cubic" else None,
                                    mu=design.mu, **extra)

    def start_run(self) -> bool:
        try:
            problem = self.problem()
        except SemiQuadError as e:
            self.info.content = f"optimisation refused: {e}"
            return False
        robot = self.studio.robot
        maxiter, popsize, seed = int(self.maxiter.value), int(self.popsize.value), int(self.seed.value)

        def job(progress, cancel):
            return optimize.optimize_step(robot, problem, seed=seed, maxiter=maxiter, popsize=popsize,
                                          progress=progress, cancel=cancel)

        self.progress.value, self.progress.visible = 0.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.stop.disabled = False
        self.info.content = f"optimising ({problem.kind}, {problem.second}, {', '.join(problem.criteria)}) ..."
        self.task.start(job)
        return True

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = message

    def _on_done(self, res: optimize.StepResult, cancelled: bool) -> None:
        self.result = res
        crit = ", ".join(f"{k} = {v:.4g}" for k, v in res.best.criteria.items())
        why = "" if res.feasible else f"  \nnot feasible: {'; '.join(res.best.reasons)}"
        with self.studio.server.atomic():
            self.progress.visible = False
            self.stop.disabled = True
            self.load.disabled = res.best.gait is None
            self.info.content = (f"{'stopped' if res.interrupted else 'done'}: best score {res.score:.5g} "
                                 f"({'feasible' if res.feasible else 'infeasible'}) after {res.iterations} "
                                 f"generations, {res.evaluations} evaluations, {res.elapsed:.1f} s  \n{crit}{why}")

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        self.stop.disabled = True
        self.info.content = f"optimisation diagnosis: {message}"

    def load_result(self) -> bool:
        """Load the best step as a gait (one undoable edit); False, state untouched, when it does not fit."""
        res = self.result
        if res is None:
            self.info.content = "optimisation: no result to load"
            return False
        try:
            doc = res.document()
        except SemiQuadError as e:
            self.info.content = f"optimised step refused: {e}"
            return False
        out = self.studio.load_document(doc, f"optimised step (score {res.score:.4g})",
                                        refused="optimised step refused")
        if not out.ok:
            self.info.content = out.message
        return out.ok

    def close(self) -> None:
        self.task.close()
