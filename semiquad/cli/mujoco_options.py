"""The MuJoCo walk's controller options shared by ``semiquad walk`` and ``semiquad robustness``.

:func:`add_controller_options` adds ``--landing-depth``, ``--landing-aim``, ``--observer`` and
``--estimate/--no-estimate``; :func:`landing` resolves the landing aim's defaults
(:func:`semiquad.engine.sensing.noisy_landing`: 1 mm straight down for noisy sensors read through
the state estimate).
"""

from __future__ import annotations

import argparse

from semiquad.cli.args import float_in


def add_controller_options(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """The four options; ``prefix`` starts the help of those that apply to MuJoCo only."""
    p.add_argument("--landing-depth", type=float_in(0.0, 0.05), default=None,
                   help="aim each step's last segment's swing foot this far below the ground [m] (default 0; "
                        "0.001 for a MuJoCo walk with --noise)")
    p.add_argument("--landing-aim", choices=["knee", "vertical"], default=None,
                   help="how the landing aim lowers the foot: the swing knee alone (default) or hip and knee, "
                        "straight down (the default with --noise)")
    p.add_argument("--observer", type=float_in(0.0, 1000.0), default=0.0,
                   help=f"{prefix}bandwidth [1/s] of the single supports' disturbance observer (default 0: none)")
    p.add_argument("--estimate", action=argparse.BooleanOptionalAction, default=None,
                   help=f"{prefix}feed the controller a model-based state estimate, a Kalman filter told the "
                        "noise (default: with --noise)")


def landing(args: argparse.Namespace) -> tuple[float, str]:
    """(depth [m], direction) of the landing aim from the parsed options."""
    from semiquad.engine.sensing import noisy_landing

    return noisy_landing(args.noise, args.estimate, args.landing_depth, args.landing_aim)
