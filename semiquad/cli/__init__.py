"""The ``semiquad`` command line: ``semiquad --help`` lists the subcommands."""

from __future__ import annotations

import argparse
import sys

from semiquad.errors import SemiQuadError


def _cmd_info(args) -> int:
    from semiquad.model.robot import Robot

    robot = Robot.load(args.robot)
    p = robot.params
    print(f"{p.name}: {p.n} links, total mass {p.total_mass:.4g} kg, from {p.source}")
    print(f"  provenance: {p.provenance}")
    for k in range(p.n):
        print(f"  link {k + 1}: l={p.l[k]:.4g} m  s={p.s[k]:.4g} m  m={p.m[k]:.4g} kg  Iy={p.Iy[k]:.4g} kg m^2")
    return 0


def _cmd_export(args) -> int:
    from semiquad.model.robot import Robot

    robot = Robot.load(args.robot)
    text = robot.to_mjcf() if args.format == "mjcf" else robot.to_urdf()
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        from semiquad.atomic_write import atomic_write

        atomic_write(args.output, text)
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


#: the options naming a file a command writes (checked before the command runs)
OUTPUT_OPTIONS = ("output", "json")

DESCRIPTION = ("SemiQuad toolkit: robot files, gait synthesis, the walk on the full model. "
               "'semiquad COMMAND --help' describes each command.")  # plain text, no RST markup


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="semiquad", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a robot file's parameters")
    p.add_argument("--robot", help="robot TOML file (default: the shipped SemiQuad)")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("export", help="export the robot as MJCF or URDF")
    p.add_argument("format", choices=["mjcf", "urdf"])
    p.add_argument("-o", "--output", help="output file (default: standard output)")
    p.add_argument("--robot", help="robot TOML file (default: the shipped SemiQuad)")
    p.set_defaults(func=_cmd_export)
    # here, not at import: the subcommands import scipy, and `semiquad.cli.args` (used by the studio's
    # command, whose first page should not wait for scipy) imports this package first
    from semiquad.cli import compare, figures, identify, import_cmd, robustness, synthesis, walk

    for module in (compare, figures, identify, import_cmd, robustness, synthesis, walk):
        module.register_cli(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from semiquad.atomic_write import check_output

        for dest in OUTPUT_OPTIONS:  # refused before any work: a device, FIFO or folder, or no such folder
            target = getattr(args, dest, None)
            if target not in (None, "-"):
                check_output(target)
        return int(args.func(args) or 0)
    except SemiQuadError as e:
        print(f"semiquad: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # an output path that cannot be written (the inputs raise SemiQuadError)
        where = f"{e.filename}: " if e.filename else ""
        print(f"semiquad: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("semiquad: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
