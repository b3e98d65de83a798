"""Which slider helps a failed check: the status line's hint on a design's first result.

A design from scratch (:mod:`semiquad.vhc.starter`) rarely passes every check: it rocks from a
standing pose, so its swing foot may never come down, or a folded joint may start past its limit.
:func:`check_hint` takes the first failed check and tries each slider of the Tune tab a small step
either way (:data:`PROBE`, one :func:`~semiquad.vhc.gait.compute_gait` each, a few ms): the slider
and direction that raise that check's margin most are named, with the value from which the check
passes when one inside the slider's range does (scanned in :data:`SCAN` steps towards its end).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.vhc.feasibility import Check
from semiquad.vhc.gait import compute_gait
from studio import panels
from studio.design import Design

PROBE = 0.02  # [rad] (mu: unitless) the step tried either way
SCAN = 12  # values tried between the current one and the slider's end


def slider_keys(design: Design) -> list[str]:
    """The keys of the design's sliders on the Tune tab (angles, switching angles in use, mu)."""
    out = []
    for key in design.keys():
        if key in ("Q", "R", "perturbation") or key.endswith(".until"):
            continue
        if key.endswith(".theta_switch") and design.value(key.replace("theta_switch", "until")) != "theta":
            continue
        out.append(key)
    return out


def slider_range(key: str, value: float) -> tuple[str, float, float]:
    """(label, min, max) of the slider the Tune tab builds for ``key`` at ``value``."""
    label, lo, hi, step = panels.slider_spec(key, value)
    lo, hi = panels.round_range(min(lo, value), max(hi, value), step)
    return label, lo, hi


def _margin(robot: Robot, design: Design, like: Check) -> float | None:
    """The margin of the check named as ``like`` (the least over its segments) for ``design``; None
    where the design does not compute."""
    try:
        checks = compute_gait(robot, design.to_gait(), samples=41).report.checks
    except (SemiQuadError, ArithmeticError, ValueError):
        return None
    same = [c.margin for c in checks if c.name == like.name]
    return min(same) if same else None


def check_hint(robot: Robot, design: Design, failed: Check,
               margin: Callable[[Robot, Design, Check], float | None] = _margin) -> str | None:
    """What moves the failed check ``failed`` of ``design`` towards passing (see the module docstring),
    or None when no slider raises its margin."""
    base = margin(robot, design, failed)
    if base is None:
        return None
    best: tuple[float, str, float] | None = None  # (gain, key, direction)
    for key in slider_keys(design):
        v = float(design.value(key))
        _, lo, hi = slider_range(key, v)
        for sign in (1.0, -1.0):
            x = float(np.clip(v + sign * PROBE, lo, hi))
            if x == v:
                continue
            m = margin(robot, design.with_value(key, x), failed)
            if m is not None and m > base and (best is None or m - base > best[0]):
                best = (m - base, key, sign)
    if best is None:
        return None
    _, key, sign = best
    v = float(design.value(key))
    label, lo, hi = slider_range(key, v)
    name = label.split(" [")[0]
    way = "up" if sign > 0 else "down"
    end = hi if sign > 0 else lo
    for x in np.linspace(v, end, SCAN + 1)[1:]:
        m = margin(robot, design.with_value(key, float(x)), failed)
        if m is not None and m >= 0:
            unit = "" if key == "mu" else " rad"
            return f"{failed.name} passes with {name} {way} to {x:.3f}{unit}"
    return f"{name} {way} helps {failed.name} most, but no value in its range passes it alone"


def failure_line(failed: Check) -> str:
    """'<check> fails: <what>' without the where and when (the Checks tab has them)."""
    what = failed.message.split(" at t = ")[0]
    return f"{failed.name} fails: {what}"
