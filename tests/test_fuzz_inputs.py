"""Seeded fuzzing of the input boundary: random mutations of the shipped gait, robot and autosave
(drop, duplicate, retype, scale a field) either load or raise a SemiQuadError, never another
exception (issue 17). Deterministic: the seeds are fixed."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from semiquad.errors import SemiQuadError
from semiquad.model.params import load_params
from semiquad.vhc.gaitfile import loads_gait

ROOT = Path(__file__).resolve().parent.parent
GAIT = json.loads((ROOT / "assets" / "gaits" / "thesis_balanced.json").read_text(encoding="utf-8"))
ROBOT_TEXT = (ROOT / "assets" / "robots" / "semiquad.toml").read_text(encoding="utf-8")

_JUNK: list[Any] = ["", "abc", "deg", None, True, False, 0, -1, 1, 2**70, 0.0, -0.0, 1e-300, 1e300, -1e300,
                    math.nan, math.inf, [], [1.0], [[1.0]], {}, {"a": 1}, "C1", "q1", "theta"]


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(doc: Any, rng: np.random.Generator, *, toml: bool) -> Any:
    doc = copy.deepcopy(doc)
    for _ in range(int(rng.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        path = paths[int(rng.integers(len(paths)))]
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key, old = path[-1], parent[path[-1]]
        op = rng.choice(["drop", "duplicate", "retype", "scale", "rename"])
        if op == "drop":
            del parent[key]
        elif op == "duplicate":
            if isinstance(parent, list):
                parent.insert(key, copy.deepcopy(old))
            else:
                parent[f"{key}_copy"] = copy.deepcopy(old)
        elif op == "rename" and isinstance(parent, dict):
            parent[str(key)[:-1] or "x"] = parent.pop(key)
        elif op == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            parent[key] = old * float(rng.choice([-1.0, 0.0, 1e-12, 0.5, 2.0, 1e6, 1e200]))
        else:
            new = copy.deepcopy(_JUNK[int(rng.integers(len(_JUNK)))])
            if toml and (new is None or (isinstance(new, int) and abs(new) >= 2**63)):
                new = "null"  # TOML has neither null nor big integers
            parent[key] = new
    return doc


def _outcome(load) -> str:
    try:
        load()
    except SemiQuadError:
        return "refused"
    return "loaded"


def test_fuzzed_gaits_load_or_raise_semiquad_error(semiquad_robot):
    """...and every gait that loads computes or raises a SemiQuadError (no overflow escapes)."""
    from semiquad.vhc.gait import compute_gait

    rng = np.random.default_rng(17)
    seen = {"loaded": 0, "refused": 0, "computed": 0}
    for _ in range(1500):
        doc = _mutate(GAIT, rng, toml=False)
        text = json.dumps(doc, allow_nan=True)
        if rng.random() < 0.1:  # a duplicated key in the text (json.dumps cannot write one)
            text = text.replace('"mu": ', '"mu": 0.5, "mu": ', 1)
        try:
            gait = loads_gait(text, source="fuzz.json").gait
        except SemiQuadError:
            seen["refused"] += 1
            continue
        seen["loaded"] += 1
        if next(iter(gait.sets.values())).n == semiquad_robot.n:
            seen[_outcome(lambda g=gait: compute_gait(semiquad_robot, g)).replace("loaded", "computed")] += 1
    assert seen["refused"] > 750 and seen["loaded"] > 25 and seen["computed"] > 10, seen


def test_fuzzed_robots_load_or_raise_semiquad_error(tmp_path):
    import tomllib

    base = tomllib.loads(ROBOT_TEXT)
    rng = np.random.default_rng(4)
    seen = {"loaded": 0, "refused": 0}
    f = tmp_path / "fuzz.toml"
    for _ in range(400):
        doc = _mutate(base, rng, toml=True)
        try:
            text = tomli_w.dumps(doc)
        except (TypeError, ValueError):  # e.g. a list mixing tables and values: not writable as TOML
            continue
        f.write_text(text, encoding="utf-8")
        seen[_outcome(lambda: load_params(f))] += 1
    assert seen["refused"] > 200 and seen["loaded"] > 10, seen


@pytest.fixture(scope="module")
def session_doc() -> dict:
    from semiquad.vhc.gaitfile import load_gait
    from studio.design import Design

    return {"schema": "semiquad.studio-session", "schema_version": 1, "saved_at": 1.7e9, "source": "fuzz",
            "design": Design.from_document(load_gait()).to_json()}


def test_fuzzed_autosaves_load_or_raise_semiquad_error(session_doc):
    from studio.state import parse_session

    rng = np.random.default_rng(11)
    seen = {"loaded": 0, "refused": 0}
    for _ in range(400):
        text = json.dumps(_mutate(session_doc, rng, toml=False), allow_nan=True)
        seen[_outcome(lambda t=text: parse_session(t, "fuzz.json", now=1.8e9))] += 1
    assert seen["refused"] > 200 and seen["loaded"] > 10, seen


# --- the classes of the second hardening pass: every generated case is refused cleanly ----------------
#
# Each generator below draws a fixed number of cases from its own seed and asserts that every one is
# refused with a SemiQuadError (or, for the studio, dropped with a message) and that nothing else
# happened: no other exception, no file opened or replaced, no control changed.

TARGETS_TEXT = (ROOT / "assets" / "identify" / "thesis.toml").read_text(encoding="utf-8")
CASES = 60  # per class


def _refused(load) -> bool:
    try:
        load()
    except SemiQuadError:
        return True
    return False


def _number_paths(doc: Any) -> list[tuple]:
    return [p for p in _paths(doc)
            if p and isinstance(_get(doc, p), (int, float)) and not isinstance(_get(doc, p), bool)]


def _string_paths(doc: Any) -> list[tuple]:
    return [p for p in _paths(doc) if p and isinstance(_get(doc, p), str)]


def _get(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _set(doc: Any, path: tuple, value: Any) -> Any:
    doc = copy.deepcopy(doc)
    parent = _get(doc, path[:-1])
    parent[path[-1]] = value
    return doc


def test_fuzzed_special_files_are_never_opened(tmp_path, session_doc):
    import os
    import socket
    import threading

    from semiquad.figures.robustness_figure import load_report
    from semiquad.model.urdf_import import read_urdf
    from semiquad.synthesis.identify_targets import load_problem
    from semiquad.synthesis.recording import load_recording
    from semiquad.vhc.gaitfile import file_sha256, load_gait
    from studio.state import load_session

    loaders = [(load_params, ".toml"), (load_gait, ".json"), (load_problem, ".toml"), (load_recording, ".csv"),
               (load_recording, ".npz"), (read_urdf, ".urdf"), (load_report, ".json"), (file_sha256, ".toml"),
               (load_session, ".json")]
    rng = np.random.default_rng(21)
    opened = []
    stop = threading.Event()
    fifos: list[Path] = []

    def watch() -> None:  # a reader that opens a FIFO is noticed (and released) here
        while not stop.wait(0.02):
            for f in list(fifos):
                try:
                    os.close(os.open(f, os.O_WRONLY | os.O_NONBLOCK))
                    opened.append(f)
                except OSError:
                    pass

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    socks = []
    refused = 0
    try:
        for i in range(CASES):
            load, suffix = loaders[int(rng.integers(len(loaders)))]
            kind = rng.choice(["fifo", "directory", "socket", "/dev/null", "/dev/zero"])
            path = tmp_path / f"case{i}{suffix}"
            if kind == "fifo":
                os.mkfifo(path)
                fifos.append(path)
            elif kind == "directory":
                path.mkdir()
            elif kind == "socket":
                s = socket.socket(socket.AF_UNIX)
                s.bind(str(tmp_path / f"s{i}"))  # a short name: AF_UNIX paths are limited
                socks.append(s)
                path = tmp_path / f"s{i}{suffix}"
                os.rename(tmp_path / f"s{i}", path)
            else:
                if load in (load_recording, read_urdf, load_session):
                    path = tmp_path / f"dev{i}{suffix}"
                    os.symlink(str(kind), path)  # a link to the device, with the suffix the loader wants
                else:
                    path = Path(str(kind))
            try:
                load(path)
            except SemiQuadError as e:
                refused += "expected a regular file" in str(e)
    finally:
        stop.set()
        watcher.join()
        for s in socks:
            s.close()
    assert refused == CASES and not opened, (refused, opened)


def test_fuzzed_big_integers_are_refused(tmp_path, session_doc):
    import tomllib

    from semiquad import inputs
    from semiquad.synthesis.identify_targets import IdentifyError, problem_from_dict
    from studio.state import parse_session

    def loads_problem(text: str, source: str):
        return problem_from_dict(inputs.loads_toml(text, source=source, error=IdentifyError), source=source)

    rng = np.random.default_rng(22)
    robot = tomllib.loads(ROBOT_TEXT)
    targets = tomllib.loads(TARGETS_TEXT)
    kinds = {"robot": 0, "gait": 0, "targets": 0, "session": 0}
    refused = 0
    for _ in range(CASES):
        what = str(rng.choice(list(kinds)))
        hexa = bool(rng.random() < 0.4)
        digits = int(rng.integers(1200, 6000)) if hexa else int(rng.integers(4301, 20000))
        lead = str(int(rng.integers(1, 10)))
        big = ("0x" + "f" + lead * (digits - 1)) if hexa else lead + "0" * (digits - 1)
        if what in ("robot", "targets"):
            doc = robot if what == "robot" else targets
            path = _number_paths(doc)[int(rng.integers(len(_number_paths(doc))))]
            marker = 123456789.25
            text = tomli_w.dumps(_set(doc, path, marker)).replace("123456789.25", big, 1)
            if what == "robot":
                f = tmp_path / "big.toml"
                f.write_text(text, encoding="utf-8")
                refused += _refused(lambda f=f: load_params(f))
            else:
                refused += _refused(lambda t=text: loads_problem(t, source="big.toml"))
        else:
            doc = GAIT if what == "gait" else session_doc
            path = _number_paths(doc)[int(rng.integers(len(_number_paths(doc))))]
            text = json.dumps(_set(doc, path, 123456789.25)).replace("123456789.25", big.removeprefix("0x"), 1)
            load = (lambda t=text: loads_gait(t, source="big.json")) if what == "gait" else (
                lambda t=text: parse_session(t, "big.json", now=1.8e9))
            refused += _refused(load)
        kinds[what] += 1
    assert refused == CASES and min(kinds.values()) > 5, (refused, kinds)


BAD_CHARACTERS = ["\0", "\x1b[31m", "\x1b]0;title\x07", "\x9b2J", "\x7f", "\ud800", "\udfff", "\x08", "\r"]


def test_fuzzed_bad_strings_are_refused(tmp_path, session_doc):
    import tomllib

    from studio.state import parse_session

    rng = np.random.default_rng(23)
    robot = tomllib.loads(ROBOT_TEXT)
    refused = 0
    for _ in range(CASES):
        what = str(rng.choice(["robot", "gait", "session", "key"]))
        bad = BAD_CHARACTERS[int(rng.integers(len(BAD_CHARACTERS)))]
        doc = {"robot": robot, "gait": GAIT, "session": session_doc, "key": GAIT}[what]
        paths = _string_paths(doc)
        path = paths[int(rng.integers(len(paths)))]
        old = _get(doc, path)
        at = int(rng.integers(len(old) + 1))
        if what == "key":  # a bad character in a key instead of a value
            new = copy.deepcopy(doc)
            parent = _get(new, path[:-1]) if isinstance(_get(new, path[:-1]), dict) else new
            parent[f"k{bad}"] = 1
        else:
            new = _set(doc, path, old[:at] + bad + old[at:])
        if what == "robot":
            text = tomli_w.dumps(new)
            refused += _refused(lambda t=text: load_params_text(t, tmp_path))
        else:
            text = json.dumps(new)
            load = (lambda t=text: parse_session(t, "s.json", now=1.8e9)) if what == "session" else (
                lambda t=text: loads_gait(t, source="s.json"))
            refused += _refused(load)
    assert refused == CASES, refused


def load_params_text(text: str, folder: Path):
    f = folder / "s.toml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    return load_params(f)


def test_fuzzed_csv_cells_are_refused():
    from semiquad.synthesis.recording import MAX_CSV_LINE, RecordingError, parse_csv

    rng = np.random.default_rng(24)
    head = "t," + ",".join(f"q{i}" for i in range(1, 6))
    rows = [[0.1 * k, 2.9 + 0.01 * k, 0.5, 2.2, 0.6, 0.6] for k in range(5)]
    bad_cells = [lambda: "1" * int(rng.integers(MAX_CSV_LINE, 4 * MAX_CSV_LINE)), lambda: "2.9\r1",
                 lambda: "2_9", lambda: "nan", lambda: "-inf", lambda: "1e999", lambda: "0x1f", lambda: "١٢",
                 lambda: "1+2j", lambda: "", lambda: "2.9\0", lambda: '"2.9', lambda: "1e"]
    refused = 0
    for _ in range(CASES):
        cells = [[repr(v) for v in r] for r in rows]
        k, j = int(rng.integers(1, len(rows))), int(rng.integers(1, 6))
        cells[k][j] = bad_cells[int(rng.integers(len(bad_cells)))]()
        text = head + "\n" + "\n".join(",".join(r) for r in cells) + "\n"
        try:
            parse_csv(text, source="fuzz.csv")
        except RecordingError as e:
            refused += f"line {k + 2}" in str(e)
    assert refused == CASES, refused


def test_fuzzed_counts_and_bounds_are_refused():
    import contextlib
    import io

    from semiquad.cli import build_parser

    options = {  # option: (command, values outside its bounds)
        ("robustness", "--samples"): ["0", "-1", "10001", "1000000000", "1.5", "nan"],
        ("robustness", "--size"): ["nan", "-1", "0.51", "50", "inf", "1e308"],
        ("robustness", "--seed"): ["-1", "4294967296", "1e3"],
        ("robustness", "--workers"): ["-1", "257", "x"],
        ("robustness", "--push"): ["nan", "-0.1", "101"],
        ("robustness", "--rate"): ["0", "-1000", "nan", "1e6"],
        ("robustness", "--noise"): ["nan", "-1", "2"],
        ("robustness", "--terrain"): ["inf", "-0.001", "0.2"],
        ("robustness", "--steps"): ["0", "1001"],
        ("walk", "--rate"): ["0", "nan", "-5"],
        ("walk", "--noise"): ["nan", "-1", "1e9"],
        ("identify", "--starts"): ["0", "1001", "1000000000"],
        ("identify", "--max-nfev"): ["0", "100001"],
        ("sweep", "--sample"): ["0", "1000001"],
        ("sweep", "--workers"): ["0", "257"],
    }
    positional = {"identify": ["t.toml"], "sweep": ["--param", "theta0=1,2"]}
    rng = np.random.default_rng(25)
    keys = sorted(options)
    refused = 0
    for _ in range(CASES):
        cmd, opt = keys[int(rng.integers(len(keys)))]
        value = options[(cmd, opt)][int(rng.integers(len(options[(cmd, opt)])))]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as e:
            build_parser().parse_args([cmd, *positional.get(cmd, []), opt, value])
        refused += e.value.code == 2 and f"argument {opt}: expected" in err.getvalue()
    assert refused == CASES, refused


def test_fuzzed_study_and_fit_settings_are_refused():
    pytest.importorskip("mujoco")
    import tomllib

    from semiquad.engine.mujoco_plant import EngineError
    from semiquad.engine.robustness import check_settings
    from semiquad.synthesis.identify_targets import IdentifyError, problem_from_dict

    rng = np.random.default_rng(26)
    bad = {"n": [0, -1, 10_001, 1.5, math.nan], "size": [-0.1, 0.6, math.nan, math.inf], "push": [-1.0, 1e9, math.nan],
           "terrain": [-1e-3, 1.0, math.inf], "seed": [-1, 2**32, 0.5], "rate": [0.0, -1.0, math.nan, 1e9],
           "noise": [-1e-9, 5.0, math.nan]}
    fit_bad = {"starts": [0, 1001, 10**9, True, 1.5], "seed": [-1, 2**32], "max_nfev": [0, 10**6],
               "polish_nfev": [-1, 10**6], "spread": [0.0, -0.7, 11.0], "diff_step": [0.0, -1e-6, 1.0]}
    targets = tomllib.loads(TARGETS_TEXT)
    refused = 0
    for i in range(CASES):
        if i % 2:
            key = sorted(bad)[int(rng.integers(len(bad)))]
            kw = {"n": 2, key: bad[key][int(rng.integers(len(bad[key])))]}
            refused += _refused(lambda kw=kw: check_settings(**kw))
        else:
            key = sorted(fit_bad)[int(rng.integers(len(fit_bad)))]
            doc = copy.deepcopy(targets)
            doc["fit"][key] = fit_bad[key][int(rng.integers(len(fit_bad[key])))]
            refused += _refused(lambda d=doc: problem_from_dict(d, source="fuzz.toml"))
    assert refused == CASES and issubclass(EngineError, SemiQuadError) and issubclass(IdentifyError, SemiQuadError)


def test_fuzzed_output_targets_are_refused(tmp_path):
    import os
    import socket

    from semiquad.atomic_write import OutputError, atomic_write

    rng = np.random.default_rng(27)
    refused = 0
    socks = []
    try:
        for i in range(CASES):
            kind = rng.choice(["fifo", "directory", "socket", "missing folder", "link to fifo"])
            path = tmp_path / f"out{i}"
            if kind == "fifo":
                os.mkfifo(path)
            elif kind == "directory":
                path.mkdir()
            elif kind == "socket":
                s = socket.socket(socket.AF_UNIX)
                s.bind(str(path))
                socks.append(s)
            elif kind == "missing folder":
                path = path / "deeper" / "file.json"
            else:
                os.mkfifo(tmp_path / f"fifo{i}")
                os.symlink(tmp_path / f"fifo{i}", path)
            before = sorted(p.name for p in tmp_path.iterdir())
            try:
                atomic_write(path, b"data")
            except OutputError:
                refused += sorted(p.name for p in tmp_path.iterdir()) == before  # nothing replaced or left
    finally:
        for s in socks:
            s.close()
    assert refused == CASES, refused


def test_fuzzed_restored_sessions_are_refused(session_doc):
    from studio.state import SessionError, parse_session

    rng = np.random.default_rng(28)
    design = json.loads(json.dumps(session_doc["design"]))  # lists, as read from a file

    def mutate() -> dict:
        d = copy.deepcopy(design)
        op = int(rng.integers(7))
        if op == 0:  # phi lists of different lengths
            st = d["sets"][int(rng.integers(len(d["sets"])))]
            key = str(rng.choice(["phi0", "phip"]))
            st[key] = st[key][: int(rng.integers(0, len(st[key])))] or st[key] + [0.1, 0.2]
        elif op == 1:  # ragged or oversized fixed-set coefficients
            rows = [[1.0, 0.0] for _ in range(5)]
            r = int(rng.integers(5))
            rows[r] = rows[r][:1] if rng.random() < 0.5 else [0.0] * int(rng.integers(26, 40))
            d["fixed_sets"] = [{"name": "P", "phase": "q1", "coefficients": rows}]
        elif op == 2:  # a value no slider allows
            key = str(rng.choice(["mu", "Q", "R", "perturbation"]))
            d[key] = float(rng.choice([1e300, -1e300, 1e4, -1.0, 1e-9]))
            if key == "perturbation" and d[key] == 1e-9:
                d[key] = 0.5
        elif op == 3:  # an angle beyond a gait file's
            st = d["sets"][int(rng.integers(len(d["sets"])))]
            key = str(rng.choice(["theta0", "thetap", "phi0", "phip"]))
            v = float(rng.choice([1e300, -1e300, 20.0, -13.0]))
            if key.startswith("phi"):
                st[key][int(rng.integers(len(st[key])))] = v
            else:
                st[key] = v
        elif op == 4:  # a second robot's sets
            extra = copy.deepcopy(d["sets"][0])
            extra["name"] = "X"
            extra["phi0"], extra["phip"] = extra["phi0"][:2], extra["phip"][:2]
            d["sets"].append(extra)
        elif op == 5:  # a fixed set of another size than the linear ones
            d["fixed_sets"] = [{"name": "P", "phase": "q1", "coefficients": [[1.0, 0.0]] * int(rng.choice([2, 3, 7]))}]
        else:  # fixed coefficients beyond a gait file's magnitude
            d["fixed_sets"] = [{"name": "P", "phase": "q1", "coefficients": [[1.0, float(rng.choice([1e13, -1e300]))]]
                                + [[1.0, 0.0]] * 4}]
        return d

    refused = 0
    for _ in range(CASES):
        doc = {**session_doc, "design": mutate()}
        try:
            parse_session(json.dumps(doc), "fuzz.json", now=1.8e9)
        except SessionError:
            refused += 1
    assert refused == CASES, refused


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    import semiquad as sq
    from semiquad.vhc.gaitfile import load_gait
    from studio.app import Studio

    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=tmp_path_factory.mktemp("fz") / "session.json",
               coalesce=0.0, with_controller=False)
    assert s.wait_idle(120)
    yield s
    s.close()


def _deliver(studio, message) -> None:
    import asyncio
    import threading

    from viser import _messages
    from viser.infra import ClientId

    for cb in studio.server.gui._websock_interface._incoming_handlers[_messages.GuiUpdateMessage]:
        out = cb(ClientId(0), message)
        if asyncio.iscoroutine(out):
            runner = threading.Thread(target=asyncio.run, args=(out,))
            runner.start()
            runner.join(30)


def test_fuzzed_gui_updates_are_refused(studio):
    """Updates a page could send that viser's page never does: other props, or a value of the wrong
    kind or beyond the control's range; every one is refused and no control changes."""
    from viser import _messages

    rng = np.random.default_rng(29)
    handles = [h for h in studio.server.gui._gui_input_handle_from_uuid.values()
               if isinstance(h._impl.value, (int, float, str)) and not h._impl.is_button]
    props = ["update_cb", "removed", "props", "sync_cb", "is_button", "uuid", "parent_container_id", "label"]
    values: list[Any] = [1e308, -1e308, 2**80, -(2**70), math.nan, math.inf, None, [], {}, "x" * 5, True,
                         [1, 2, 3], "\x1b[2J"]
    refused = 0
    for _ in range(CASES):
        h = handles[int(rng.integers(len(handles)))]
        state = h._impl
        snapshot = (state.value, list(state.update_cb), state.props, state.removed, state.sync_cb)
        if rng.random() < 0.5:
            updates = {str(rng.choice(props)): copy.deepcopy(values[int(rng.integers(len(values)))])}
            if rng.random() < 0.5:
                updates["value"] = state.value
        else:
            lo, hi = getattr(state.props, "min", None), getattr(state.props, "max", None)
            pool = [v for v in values if not (isinstance(state.value, str) and isinstance(v, str) and v.isprintable())]
            if isinstance(state.value, (int, float)) and not isinstance(state.value, bool):
                pool += [v for v in ((lo - 1.0) if lo is not None else None, (hi + 1.0) if hi is not None else None)
                         if v is not None]
                pool = [v for v in pool if not isinstance(v, bool)] + ["1.0"]
            updates = {"value": copy.deepcopy(pool[int(rng.integers(len(pool)))])}
        studio.status = ("", "")
        studio.tune_message.show("", "info")
        _deliver(studio, _messages.GuiUpdateMessage(state.uuid, updates))
        same = (state.value, list(state.update_cb), state.props, state.removed, state.sync_cb) == snapshot
        said = studio.tune_message.content if studio.tune_message.kind == "error" else studio.status[0]
        ok = same and "edit refused" in said
        refused += ok
        if not ok:
            print("not refused:", state.props, updates, studio.status)
    assert refused == CASES, refused


def test_fuzzed_frames_are_dropped():
    """Random bytes, text, and valid page messages with one field of a wrong type or an unknown type."""
    import msgspec
    from viser import _messages

    from studio.input_guard import decode_frame

    rng = np.random.default_rng(30)
    good = [_messages.GuiUpdateMessage("abc", {"value": 1.0}).as_serializable_dict(),
            _messages.ViewerCameraMessage((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1.0, 0.01, 100.0, 480, 640,
                                          (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)).as_serializable_dict()]
    junk: list[Any] = [None, [], [1, 2], {"a": 1}, 1e308, 2**60, "x", b"\xff", math.nan, True]
    dropped = 0
    for _ in range(CASES):
        kind = int(rng.integers(4))
        if kind == 0:
            frame: Any = bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
        elif kind == 1:
            frame = "text frame " + str(int(rng.integers(1000)))
        elif kind == 2:
            d = copy.deepcopy(good[int(rng.integers(len(good)))])
            d["type"] = str(rng.choice(["NoSuchMessage", "", "GuiUpdateMessageX", "__class__"]))
            frame = msgspec.msgpack.encode(d)
        else:
            d = copy.deepcopy(good[int(rng.integers(len(good)))])
            field = str(rng.choice([k for k in d if k != "type"]))
            old = d[field]

            def wrong(v: Any, old: Any = old) -> bool:  # of another type than the field's
                if isinstance(old, float):
                    return isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                if isinstance(old, (list, tuple)):
                    return not isinstance(v, (list, tuple)) or (len(v) != len(old) and v != [])
                return type(v) is not type(old)

            choices = [v for v in junk if wrong(v)]
            d[field] = choices[int(rng.integers(len(choices)))]
            frame = msgspec.msgpack.encode(d)
        message, why = decode_frame(frame, _messages.Message)
        dropped += message is None and bool(why)
    assert dropped == CASES, dropped
