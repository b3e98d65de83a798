"""``semiquad-studio [GAIT.json] [--robot ROBOT.toml] [--host 127.0.0.1] [--port 8080]``.

Loads and validates the files before the server starts (exit code 2 with the reason otherwise),
checks the host can be bound and the port is in 0..65535, binds to 127.0.0.1 unless told otherwise
(warning for any other host) and prints the URL (IPv6 hosts in brackets: ``http://[::1]:8080``).
A corrupt or unreadable autosave is moved aside with a warning before the studio starts, so the
named (or shipped) gait opens.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import os
import signal
import socket
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from semiquad.atomic_write import check_output
from semiquad.cli.args import int_in
from semiquad.errors import SemiQuadError
from semiquad.model.params import DEFAULT_ROBOT
from semiquad.model.robot import Robot
from semiquad.vhc.gaitfile import GaitDocument, file_sha256, load_gait, resolve_robot_path, robot_not_found
from semiquad.vhc.starter import starter_design
from studio.origin import format_url
from studio.state import default_autosave_path, load_session


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="semiquad-studio", description="Tune SemiQuad gaits live in the browser.")
    p.add_argument("gait", nargs="?", type=Path, help="gait JSON file (default: the shipped thesis gait)")
    p.add_argument("--robot", type=Path, help="robot TOML file (default: the gait file's robot, else SemiQuad)")
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int_in(0, 65535), default=8080, help="port (0: any free port; default 8080)")
    p.add_argument("--autosave", type=Path, default=None,
                   help=f"session autosave file (default {default_autosave_path('<robot>', 8080)}, one per "
                        "robot file's SHA-256 and port; $SEMIQUAD_STUDIO_STATE sets its folder)")
    p.add_argument("--no-autosave", action="store_true", help="do not autosave or offer to restore (hermetic runs)")
    p.add_argument("--restore", choices=("ask", "yes", "no"), default="ask",
                   help="an autosaved session that differs from the file: offer it (default), restore it, ignore it")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="also let pages from ORIGIN drive the studio, e.g. a reverse proxy's https://host "
                        "(repeatable; by default only the studio's own page may)")
    return p.parse_args(argv)


def is_local(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve() or _sha256(Path(a)) == _sha256(Path(b))
    except OSError:
        return False


#: Q multiplier a from-scratch design starts with. The shipped weights were chosen on SemiQuad's C1
#: (w_I = 1e4, semiquad.control.tuning); on a starter's small orbit that weight on I makes the Riccati
#: problem ill-conditioned (the acrobot's Hamiltonian multipliers reach 1e185, its closed loop from
#: 0.01 rad fails), while Q x 0.01 converges on both example robots (2 periods from 0.01 rad: max |y|
#: 1.3e-2, 2.7e-3 acrobot; 1.0e-2, 1.8e-3 kneed walker). The Control tab's Q slider tunes it further.
STARTER_Q_SCALE = 0.01


def _from_scratch(robot: Robot, robot_path: Path) -> GaitDocument:
    """A design from scratch for a robot without a gait: one linear set (eq. 36) from a standing pose
    and a small lean (:func:`semiquad.vhc.starter.starter_design`), said on the terminal."""
    start = starter_design(robot)
    # the gait runs S1 from rest to its turning point: half of the closed rocking orbit (eq. 12 is
    # conservative: the way back takes as long), the period the status line shows
    print(f"semiquad-studio: no gait given for {robot.params.name}: starting a design from scratch (set S1 "
          f"from a standing pose leaning {start.lean:.3g} rad, run from rest to its turning point: gait period "
          f"{start.period / 2:.3f} s, half of the rocking orbit's {start.period:.3f} s"
          + ("; the robot is front-back symmetric: the mirrored step can be added" if start.mirrored_step else "")
          + ")", file=sys.stderr)
    return GaitDocument(start.gait, str(robot_path.resolve()), _sha256(robot_path))


def check_host(host: str) -> None:
    """Refuse a host this machine cannot listen on (viser would retry it forever)."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as e:
        raise SemiQuadError(f"--host {host!r}: expected an address or name of this machine, found none ({e})") from None
    last: OSError | None = None
    for family, kind, proto, _, addr in infos:
        try:
            with socket.socket(family, kind, proto) as s:
                s.bind(addr)
            return
        except OSError as e:
            last = e
    raise SemiQuadError(f"--host {host!r}: cannot listen on it ({last.strerror if last else 'no address'})")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``semiquad-studio`` and ``python -m studio``."""
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    os.environ.setdefault("SEMIQUAD_CACHE", str(Path.home() / ".cache" / "semiquad"))
    try:
        if args.gait is not None and not args.gait.exists():  # a FIFO or folder: load_gait says what it is
            raise SemiQuadError(f"{args.gait}: no such gait file")
        doc = load_gait(args.gait)
        robot_path = args.robot
        if robot_path is None and args.gait is not None:
            found = resolve_robot_path(doc, args.gait)
            if (found is None and doc.robot_sha256) or (found is not None and not found.is_file()):
                print(f"semiquad-studio: warning: {robot_not_found(doc, found)}; using the shipped SemiQuad",
                      file=sys.stderr)
            robot_path = found if found is not None and found.is_file() else None
        scratch = args.gait is None and robot_path is not None and not _same_file(robot_path, DEFAULT_ROBOT)
        if not scratch and robot_path is not None and Path(robot_path).is_file() and doc.robot_sha256 \
                and _sha256(robot_path) != doc.robot_sha256:  # (a design from scratch has no gait file)
            print(f"semiquad-studio: warning: {robot_path} differs from the robot file the gait was tuned "
                  "for (SHA-256 mismatch)", file=sys.stderr)
        if robot_path is not None and not Path(robot_path).exists():
            raise SemiQuadError(f"{robot_path}: no such robot file")
        robot = Robot.load(robot_path)
        robot_sha = _sha256(Path(robot_path) if robot_path is not None else DEFAULT_ROBOT)
        q_scale: float | None = None
        n = next(iter(doc.gait.sets.values())).n
        if scratch and robot_path is not None:
            doc = _from_scratch(robot, Path(robot_path))  # a robot of its own: no shipped gait fits it
            q_scale = STARTER_Q_SCALE
        elif n != robot.n:
            raise SemiQuadError(f"the gait has {n} coordinates but the robot {robot.n} links")
        check_host(args.host)
        autosave = None if args.no_autosave else (args.autosave or default_autosave_path(robot_sha, args.port))
        if autosave is not None:  # a FIFO or device is never opened, renamed or replaced
            check_output(autosave, make_parents=True)
    except SemiQuadError as e:
        print(f"semiquad-studio: error: {e}", file=sys.stderr)
        return 2
    if not is_local(args.host):
        print(f"semiquad-studio: warning: serving on {args.host}: anyone who can reach this machine can "
              "use and change the studio", file=sys.stderr)
    if autosave is not None:
        _, warning = load_session(autosave)  # a bad file is moved aside here, before anything can write it
        if warning:
            print(f"semiquad-studio: warning: {warning}", file=sys.stderr)
    from studio.app import Studio  # imports viser; after the checks so errors come fast

    studio = Studio(robot, doc, gait_path=args.gait, robot_path=robot_path, host=args.host, port=args.port,
                    autosave=autosave, restore="no" if args.no_autosave else args.restore,
                    allowed_origins=tuple(args.allow_origin), q_scale=q_scale)
    print(f"SemiQuad Studio: {format_url(args.host, studio.port)}  (Ctrl+C to stop)", flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(1.0):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        studio.close()
    return 0


def _sha256(path: Path) -> str | None:
    try:
        return file_sha256(path)
    except OSError as e:
        raise SemiQuadError(f"{path}: cannot read robot file ({e.strerror or e})") from None


if __name__ == "__main__":
    sys.exit(main())
