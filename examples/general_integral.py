"""Solve eq. (12) two independent ways and check the general integral of eq. (20) along the solution.

    python examples/general_integral.py [--set C1] [--theta0 2.895]

The closed form of eqs. (21)-(22) (``half_swing``) against scipy's time integration of eq. (12)
(``integrate``): the same turning point and half period, and I(theta, dtheta; theta0, 0) stays at
zero along the time-integrated motion.
"""

from __future__ import annotations

import argparse

import numpy as np

import semiquad as sq
from semiquad.vhc.reduced import general_integral, half_swing, integrate


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--set", default="C1", choices=sorted(sq.thesis_sets()))
    ap.add_argument("--theta0", type=float, default=2.895)
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    cs = sq.thesis_sets()[args.set]
    closed = half_swing(robot, cs, args.theta0)
    timed = integrate(robot, cs, args.theta0, 0.0, stop_at=("turning",), max_step=0.02)
    print(f"closed form : turns at {closed.theta_end:.8f} rad after {closed.duration:.8f} s ({closed.end})")
    print(f"integration : turns at {timed.theta[-1]:.8f} rad after {timed.t[-1]:.8f} s ({timed.end})")
    inside = slice(1, -1)  # the general integral's own grid covers the open range
    I = general_integral(robot, cs, timed.theta[inside], timed.dtheta[inside], args.theta0, 0.0)
    print(f"max |I| along the integrated motion: {np.abs(I).max():.2e} (rad/s)^2 "
          f"over {I.size} samples; max dtheta^2 {np.max(timed.dtheta**2):.2e}")


if __name__ == "__main__":
    main()
