"""Issue 17: every bad input gets a clear error (a SemiQuadError naming the file and field, expected
vs found), the CLI exits 2 without a traceback, and a corrupt autosave never stops the studio.

The corpus is tests/bad_inputs/ (regenerate: ``python tests/bad_inputs/make_corpus.py``); inputs
too large to commit are built here in tmp_path.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import subprocess
import sys
import threading
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import semiquad as sq
from semiquad import inputs
from semiquad.cli import build_parser
from semiquad.cli import main as cli
from semiquad.errors import SemiQuadError
from semiquad.model.params import ParameterError, load_params
from semiquad.synthesis.recording import MAX_SAMPLES, RecordingError, load_recording, parse_npz
from semiquad.synthesis.reparam import ReparamError, reparameterize
from semiquad.vhc.gait import Gait, Segment, compute_gait, thesis_sets
from semiquad.vhc.gaitfile import GaitFileError, load_gait, loads_gait

ROOT = Path(__file__).resolve().parent.parent
CORPUS = Path(__file__).resolve().parent / "bad_inputs"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

ROBOTS = {
    "limit_section.toml": r"field 'limit': unknown section 'limit'; did you mean 'limits'\?",
    "unknown_section.toml": r"unknown section 'motor'; did you mean 'motors'\?",
    "unknown_key.toml": r"field 'links.Iyy': unknown field 'Iyy'; did you mean 'Iy'\?",
    "gyration_568m.toml": r"field 'links.Iy\[2\]': expected Iy <= m l\^2 .*radius of gyration.*found 1000000.0",
    "g_zero.toml": r"field 'robot.g': expected gravity 0 < g <= 100 m/s\^2.*found 0.0",
    "g_negative.toml": r"field 'robot.g': expected gravity 0 < g.*found -9.81",
    "g_nan.toml": r"field 'robot.g': expected a finite number, found nan",
    "mass_1e300.toml": r"field 'links.m\[2\]': expected a mass <= 10000 kg, found 1e\+300",
    "n_exponent_1000.toml": r"field 'robot.N_exponent': expected 0 <= N_exponent <= 3.*found 1000",
    "length_1e200.toml": r"field 'links.l\[2\]': expected a length <= 100 m, found 1e\+200",
    "non_utf8.toml": r"not valid TOML: line 36, byte \d+: expected UTF-8 text, found byte 0xe9",
    "deep_nesting.toml": r"nested 3000 levels deep: expected at most 32",
    "links_13.toml": r"field 'links.l': expected at most 12 links, found 13",
    "integer_5000_digits.toml": r"expected numbers within the float range \(at most 4300 digits\), found an "
                                r"integer of 5000 digits",
    "name_ansi_escape.toml": r"field 'robot.name': expected text without control characters, found "
                             r"'Semi\\x1b\[2J\\x1b\[31mQuad'",
    "singular_mass_matrix.toml": r"field 'links': link 5 \(the last\): expected it to add inertia to the mass "
                                 r"matrix .*found its COM on the joint \(c = 0 m\), Iy = 0 and Ia = 0",
    "hex_integer_5000_digits.toml": r"field 'robot.N': expected a finite number, found an integer of about 6021 digits",
}
GAITS = {
    "units_deg.json": r"'units.angle' expected 'rad' .*found 'deg'",
    "units_unknown.json": r"units: unknown field 'mass'",
    "duplicate_mu.json": r"duplicate key 'mu' .*found values 0.6 and 0.01",
    "mu_1e308.json": r"'mu' expected a friction coefficient 0 < mu <= 10, found 1e\+308",
    "mu_infinity.json": r"expected finite numbers, found the literal Infinity",
    "mu_huge_integer.json": r"field 'mu': expected a finite number, found an integer of 401 digits",
    "phase_variable.json": r"'phase_variable' expected 'q1' or 'general', found 'q9'",
    "coefficient_1e300.json": r"sets\[0\] \(C1\): 'coefficients\[1\]\[0\]' expected \|c\| <= 1e\+12, found 1e\+300",
    "coefficient_string.json": r"'coefficients\[1\]\[0\]' expected a finite number, found '6.5'",
    "deep_nesting.json": r"nested 100000 levels deep: expected at most 32",
    "non_utf8.json": r"not valid JSON: line 1, byte \d+: expected UTF-8 text, found byte 0xff",
    "unknown_top_field.json": r"unknown field 'segmentz'; did you mean 'segments'\?",
    "too_many_sets.json": r"'sets' expected at most 32 constraint sets, found 40",
    "theta0_1e200.json": r"sets\[0\] \(C1\): 'theta0' expected a value within \+-12.57 rad, found 1e\+200",
    "links_1.json": r"'robot.links' expected an integer 2..12, found 1",
    "robot_file_nul.json": r"field 'robot.file': expected text without control characters, found "
                           r"'\.\./robots/semi\\x00quad\.toml'",
    "name_lone_surrogate.json": r"field 'name': expected UTF-8 text, found a lone surrogate U\+D800 in 'gait \\ud800'",
    "set_name_lone_surrogate.json": r"field '(sets|segments)\[\d\]\.(name|set)': expected UTF-8 text, found a lone "
                                    r"surrogate U\+DC80",
    "mu_integer_5000_digits.json": r"expected numbers within the float range \(at most 4300 digits\), found an "
                                   r"integer of 5000 digits",
}
RECORDINGS = {
    "string_time.npz": (RecordingError, r"array 't': expected real numbers, found dtype <U"),
    "complex.npz": (RecordingError, r"array 'q': expected real numbers, found dtype complex128"),
    "bool_time.npz": (RecordingError, r"array 't': expected real numbers, found dtype bool"),
    "wrong_shape.npz": (RecordingError, r"array 'q': expected shape \(60, 5\), found \(60, 3\)"),
    "not_a_zip.npz": (RecordingError, r"not a readable .npz archive"),
    "two_rows.csv": (RecordingError, r"dq is differentiated numerically, which needs t of shape \(m >= 3,\)"),
    "complex_cell.csv": (RecordingError, r"line 3, column 2 \(q1\): expected a number, found '1\+2j'"),
    "underscore_cell.csv": (RecordingError, r"line 3, column 2 \(q1\): expected a number, found '2_9'"),
    "exponent_overflow.csv": (RecordingError, r"line 3, column 2 \(q1\): expected a finite number, found '1e999'"),
    "carriage_return.csv": (RecordingError, r"line 3: expected one sample per line, found a carriage return inside"),
    "constant_columns.csv": (ReparamError, r"the phase F\(q\) does not advance .*expected > 0"),
}
SESSIONS = {
    "bad_json.json": r"not valid JSON",
    "saved_at_yesterday.json": r"saved_at: expected a UNIX time \[s\] between 0 and now, found 'yesterday'",
    "saved_at_1e300.json": r"saved_at: expected a UNIX time .*found 1e\+300",
    "nan_in_design.json": r"expected finite numbers, found the literal NaN",
    "mu_string.json": r"design.mu: expected a finite number, found '0.6'",
    "mirrored_string.json": r"segments\[0\]: expected a set name and mirrored true/false",
    "mu_negative.json": r"design: mu: expected a value > 0, found -1.0",
    "deep_nesting.json": r"nested 50000 levels deep: expected at most 32",
    "non_utf8.json": r"expected UTF-8 text, found byte 0xff",
    "name_ansi_escape.json": r"field 'design.name': expected text without control characters, found 'gait \\x1b\[31m'",
    "phip_shorter_than_phi0.json": r"design.sets\[0\].phip: expected 4 angles \(as phi0\), found 2",
    "fixed_set_ragged.json": r"design.fixed_sets\[0\].coefficients\[4\]: expected 2 coefficients \(as row 0, at most "
                             r"25\), found 1",
    "q_1e300.json": r"design: Q: expected a value in \[0.001, 1000\], found 1e\+300",
    "perturbation_-1e300.json": r"design: perturbation: expected a value in \[0, 0.1\], found -1e\+300",
    "mu_1e300.json": r"design: mu: expected a value in \[0, 10\], found 1e\+300",
    "theta0_1e300.json": r"design: C1.theta0: expected a value in \[-12.5664, 12.5664\], found 1e\+300",
}


def test_corpus_is_complete():
    for sub, table in (("robots", ROBOTS), ("gaits", GAITS), ("recordings", RECORDINGS), ("sessions", SESSIONS)):
        assert sorted(p.name for p in (CORPUS / sub).iterdir()) == sorted(table), sub


def _cli_refuses(argv, capsys, match: str) -> str:
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("semiquad: error: ") and "Traceback" not in err
    assert __import__("re").search(match, err), err
    return err


# --- robots ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_bad_robot_file(name, capsys):
    f = CORPUS / "robots" / name
    with pytest.raises(ParameterError, match=ROBOTS[name]) as e:
        load_params(f)
    assert str(e.value).startswith(str(f)) and isinstance(e.value, ValueError)
    _cli_refuses(["info", "--robot", str(f)], capsys, ROBOTS[name])


def test_robot_file_size_is_refused_before_parsing(tmp_path):
    f = tmp_path / "big.toml"
    f.write_bytes(b"# " + b"x" * inputs.MAX_ROBOT_BYTES)
    with pytest.raises(ParameterError, match=r"big.toml: robot file of 1 MiB: expected at most 1 MiB"):
        load_params(f)


def test_shipped_robots_are_within_bounds():
    for f in (ROOT / "assets" / "robots" / "semiquad.toml", ROOT / "assets" / "recordings" / "robot.toml"):
        p = load_params(f)
        assert np.all(np.sqrt(p.Iy / p.m) <= p.l) and p.g > 0


# --- gaits -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(GAITS))
def test_bad_gait_file(name, capsys, tmp_path):
    f = CORPUS / "gaits" / name
    with pytest.raises(GaitFileError, match=GAITS[name]) as e:
        load_gait(f)
    assert str(e.value).startswith(str(f))
    with pytest.raises(GaitFileError, match=GAITS[name]):  # a studio upload takes the same path
        loads_gait(f.read_bytes(), source=name)
    _cli_refuses(["figures", str(tmp_path / "out"), "--gait", str(f)], capsys, GAITS[name])
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_gait_upload_size_is_refused():
    with pytest.raises(GaitFileError, match=r"up.json: gait file of .* expected at most 2 MiB"):
        loads_gait(b" " * (inputs.MAX_GAIT_BYTES + 1), source="up.json")


def test_shipped_gait_round_trips_through_the_strict_reader():
    text = (ROOT / "assets" / "gaits" / "thesis_balanced.json").read_bytes()
    assert loads_gait(text).gait == load_gait().gait


def test_unreachable_switching_surface_is_a_failed_check(semiquad_robot):
    """C1 from rest at 2.895 rad turns near 2.91 rad: theta_s = 3.2 rad is never reached."""
    sets = thesis_sets()
    bad = Gait(sets, (Segment("C1", start_theta=2.895, until="theta", theta_switch=3.2),))
    res = compute_gait(semiquad_robot, bad)
    fails = [c for c in res.report.failures if c.name == "switching surface reached"]
    assert len(fails) == 1 and not res.report.ok
    assert "theta_s = 3.2000 rad is not reached" in fails[0].message and "turns at theta = 2.91" in fails[0].message
    assert fails[0].margin < 0
    turning = compute_gait(semiquad_robot, Gait(sets, (Segment("C1", start_theta=2.895),)))
    assert res.segments[0].swing.theta_end == pytest.approx(turning.segments[0].swing.theta_end)
    reached = compute_gait(semiquad_robot, Gait(sets, (Segment("C1", start_theta=2.895, until="theta",
                                                               theta_switch=2.9),)))
    assert reached.segments[0].swing.end == "switch"
    assert not [c for c in reached.report.checks if c.name == "switching surface reached"]


# --- recordings ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(RECORDINGS))
def test_bad_recording(name, capsys):
    f = CORPUS / "recordings" / name
    err, match = RECORDINGS[name]
    with pytest.raises(err, match=match) as e:
        reparameterize(None, load_recording(f))
    assert name in str(e.value)
    _cli_refuses(["reparam", str(f), "--no-compare"], capsys, match)


def _bomb(path: Path, member: str, nbytes: int) -> None:
    """An NPZ whose ``member`` is a float64 vector of ``nbytes`` zeros, written in chunks."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (nbytes // 8,)})
    chunk = bytes(1 << 20)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open(f"{member}.npy", "w", force_zip64=True) as f:
            f.write(header.getvalue())
            for _ in range(nbytes // len(chunk)):
                f.write(chunk)


def test_npz_bomb_is_refused_by_its_header_without_allocating(tmp_path):
    f = tmp_path / "bomb.npz"
    _bomb(f, "t", 256 << 20)  # 256 MiB inflated
    with zipfile.ZipFile(f, "a") as zf:
        zf.writestr("q.npy", b"")  # present, never read: 't' is refused first
    data = f.read_bytes()
    assert len(data) < 1 << 20  # under a megabyte on disk
    tracemalloc.start()
    try:
        with pytest.raises(RecordingError, match=rf"array 't': expected shape \(m,\), 2 <= m <= {MAX_SAMPLES}, "
                                                 rf"found \({(256 << 20) // 8},\)"):
            parse_npz(data, source="bomb.npz")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20, peak


def test_npz_reads_only_the_members_it_needs(tmp_path):
    good = io.BytesIO()
    t = np.linspace(0, 1, 50)
    q = np.column_stack([2.9 + 0.05 * t] + [np.full_like(t, 0.5)] * 4)
    np.savez(good, t=t, q=q)
    f = tmp_path / "extra.npz"
    _bomb(f, "junk", 64 << 20)
    with zipfile.ZipFile(f, "a") as zf, zipfile.ZipFile(io.BytesIO(good.getvalue())) as g:
        for n in g.namelist():
            zf.writestr(n, g.read(n))
    tracemalloc.start()
    try:
        rec = load_recording(f)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(rec) == 50 and rec.derived == ("dq", "ddq")
    assert peak < 8 << 20, peak


def test_complex_arrays_are_refused_in_memory():
    from semiquad.synthesis.recording import from_arrays

    t = np.linspace(0, 1, 10)
    with pytest.raises(RecordingError, match=r"q: expected real numbers, found complex numbers"):
        from_arrays(t, np.ones((10, 5)) * (1 + 1j))


# --- CLI arguments ---------------------------------------------------------------------------------


@pytest.mark.parametrize("argv, match", [
    (["walk", "--steps", "0"], r"argument --steps: expected an integer in 1..1000, found '0'"),
    (["walk", "--steps", "-1"], r"argument --steps: expected an integer in 1..1000, found '-1'"),
    (["walk", "--offset", "nan"], r"argument --offset: expected a finite number in \[0, 1\]"),
    (["reparam", "x.csv", "--order", "0"], r"argument --order: expected an integer in 1..24"),
    (["reparam", "x.csv", "--phase", "de"], r"argument --phase: invalid choice: 'de'"),
    (["sweep", "--param", "theta0=1:2:3", "--workers", "0"], r"argument --workers"),
    (["optimize", "--maxiter", "-5"], r"argument --maxiter: expected an integer in 1..100000"),
    (["robustness", "--samples", "1000000000"], r"argument --samples: expected an integer in 1..10000"),
    (["robustness", "--size", "nan"], r"argument --size: expected a finite number in \[0, 0.5\], found 'nan'"),
    (["robustness", "--size", "-1"], r"argument --size: expected a finite number in \[0, 0.5\], found '-1'"),
    (["robustness", "--size", "50"], r"argument --size: expected a finite number in \[0, 0.5\], found '50'"),
    (["robustness", "--seed", "-1"], r"argument --seed: expected an integer in 0..4294967295, found '-1'"),
    (["robustness", "--workers", "-1"], r"argument --workers: expected an integer in 0..256, found '-1'"),
    (["robustness", "--push", "nan"], r"argument --push: expected a finite number in \[0, 100\]"),
    (["robustness", "--rate", "0"], r"argument --rate: expected a finite number in \(0, 100000\]"),
    (["robustness", "--terrain", "inf"], r"argument --terrain: expected a finite number in \[0, 0.1\]"),
    (["walk", "--engine", "mujoco", "--rate", "0"], r"argument --rate: expected a finite number in \(0, 100000\]"),
    (["walk", "--noise", "nan"], r"argument --noise: expected a finite number in \[0, 1\], found 'nan'"),
    (["identify", "t.toml", "--max-nfev", "1000000000"], r"argument --max-nfev: expected an integer in 1..100000"),
])
def test_cli_refuses_bad_arguments_with_exit_2(argv, match, capsys):
    with pytest.raises(SystemExit) as e:
        cli(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and __import__("re").search(match, err), err


def test_cli_value_errors_are_messages(capsys):
    _cli_refuses(["optimize", "--criterion", "max_speed_sum=fast"], capsys,
                 r"--criterion max_speed_sum: expected comma-separated numbers, found 'fast'")
    _cli_refuses(["sweep", "--param", "theta0=1:2:0.5"], capsys, r"--param theta0: N expected an integer")
    _cli_refuses(["sweep", "--param", "theta0=1,nan"], capsys, r"--param theta0: expected finite numbers")


def test_reparam_help_names_the_accepted_phase_methods():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    p = sub.choices["reparam"]
    phase = next(a for a in p._actions if a.dest == "phase")
    text = p.format_help()
    assert set(phase.choices) == {"lp", "differential_evolution"}
    assert "--phase differential_evolution" in text.replace("\n", " ") and " de:" not in text


def test_cli_subprocess_has_no_traceback():
    f = CORPUS / "robots" / "non_utf8.toml"
    r = subprocess.run([sys.executable, "-m", "semiquad.cli", "info", "--robot", str(f)], env=ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    assert "expected UTF-8 text" in r.stderr


# --- the studio's launcher and autosave ------------------------------------------------------------


@pytest.mark.parametrize("argv, match", [
    (["--port", "99999"], r"argument --port: expected an integer in 0..65535, found '99999'"),
    (["--port", "-1"], r"argument --port: expected an integer in 0..65535"),
    (["--host", "no-such-host.invalid"], r"--host 'no-such-host.invalid': expected an address or name"),
    (["--robot", str(CORPUS / "robots" / "non_utf8.toml")], r"expected UTF-8 text, found byte 0xe9"),
    ([str(CORPUS / "gaits" / "duplicate_mu.json")], r"duplicate key 'mu'"),
])
def test_studio_launcher_refuses_with_exit_2(argv, match):
    r = subprocess.run([sys.executable, "-m", "studio", "--no-autosave", *argv], env=ENV, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    assert __import__("re").search(match, r.stderr), r.stderr


def test_urls_of_ipv6_hosts():
    from studio.origin import format_url

    assert format_url("::1", 8080) == "http://[::1]:8080"
    assert format_url("::", 8080) == "http://[::1]:8080"
    assert format_url("fe80::1%eth0", 80) == "http://[fe80::1%eth0]:80"
    assert format_url("0.0.0.0", 1) == "http://127.0.0.1:1"
    assert format_url("localhost", 2) == "http://localhost:2"


@pytest.mark.parametrize("name", sorted(SESSIONS))
def test_corrupt_autosave_is_moved_aside(name, tmp_path):
    from studio.state import load_session, read_session

    f = tmp_path / "session.json"
    shutil.copy(CORPUS / "sessions" / name, f)
    original = f.read_bytes()
    session, warning = load_session(f)
    assert session is None and warning is not None
    assert __import__("re").search(SESSIONS[name], warning), warning
    moved = [p for p in tmp_path.iterdir() if p.name.startswith("session.json.corrupt-")]
    assert not f.exists() and len(moved) == 1 and moved[0].read_bytes() == original
    assert str(moved[0]) in warning
    assert read_session(f) is None and load_session(f) == (None, None)  # nothing left to read


def test_valid_autosave_is_read_and_kept(tmp_path):
    from studio.design import Design
    from studio.state import load_session, write_session

    d = Design.from_document(load_gait()).with_value("mu", 0.5)
    f = tmp_path / "session.json"
    write_session(f, d, "test")
    s, w = load_session(f)
    assert w is None and s is not None and s.design == d and f.exists()


@pytest.mark.parametrize("restore", ["yes", "ask", "no"])
def test_studio_opens_the_shipped_gait_over_a_corrupt_autosave(restore, tmp_path):
    from studio.app import Studio
    from studio.state import load_session

    f = tmp_path / "session.json"
    shutil.copy(CORPUS / "sessions" / ("nan_in_design.json" if restore != "no" else "saved_at_1e300.json"), f)
    original = f.read_bytes()
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=f, restore=restore, coalesce=0.0, with_controller=False)
    try:
        assert s.state.design == s.state.loaded and s.gui_status.restore_folder is None
        assert s.state.revision == 0 and not f.exists()  # moved aside, never rewritten
        moved = next(tmp_path.glob("session.json.corrupt-*"))
        assert moved.read_bytes() == original
        s.state.edit("mu", 0.55)
        assert load_session(f)[0].design.mu == 0.55 and s.state.autosave_error is None
    finally:
        s.close()


def test_studio_process_starts_on_a_corrupt_autosave(tmp_path):
    f = tmp_path / "session.json"
    shutil.copy(CORPUS / "sessions" / "saved_at_yesterday.json", f)
    p = subprocess.Popen([sys.executable, "-m", "studio", "--port", "0", "--autosave", str(f), "--restore", "yes"],
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        timer = threading.Timer(120, p.kill)  # never hang the suite
        timer.start()
        lines = []
        for line in p.stdout:  # viser's banner comes first
            lines.append(line)
            if line.startswith("SemiQuad Studio: "):
                break
        timer.cancel()
        assert lines and lines[-1].startswith("SemiQuad Studio: http://127.0.0.1:"), lines
    finally:
        p.terminate()
        _, err = p.communicate(timeout=60)
    assert "warning: ignoring the autosave" in err and "found 'yesterday'" in err and "Traceback" not in err
    assert next(tmp_path.glob("session.json.corrupt-*")).exists()


def test_autosave_error_persists_until_a_write_succeeds(tmp_path):
    from studio.design import Design
    from studio.state import StudioState

    blocker = tmp_path / "state"
    blocker.write_text("a file where the folder should be")
    st = StudioState(Design.from_document(load_gait()), autosave=blocker / "session.json")
    st.edit("mu", 0.5)
    assert st.autosave_error is not None and "edits are not being saved" in st.autosave_error
    st.edit("mu", 0.4)
    assert st.autosave_error is not None  # still failing: still reported
    blocker.unlink()
    st.edit("mu", 0.3)
    assert st.autosave_error is None and (blocker / "session.json").exists()


# --- the boundary itself ---------------------------------------------------------------------------


def test_nesting_scan_skips_strings_and_comments():
    assert inputs.nesting_depth('{"a": "[[[[[[[[[[", "b": [[1]]}') == 3
    assert inputs.nesting_depth('a = "[[[["  # [[[[[\nb = [[1]]\n', toml=True) == 2
    assert inputs.nesting_depth("x = '''\n[[[[\n'''\n", toml=True) == 0


def test_dotted_keys_nesting_is_limited():
    text = "a." * 40 + "b = 1\n"
    with pytest.raises(ParameterError, match=r"nested deeper than 32 levels"):
        inputs.loads_toml(text, source="dots.toml", error=ParameterError)


def test_nearest_names():
    assert inputs.nearest("limit", ["limits", "links", "motors", "robot"]) == "limits"
    assert inputs.nearest("zzz", ["limits"]) is None
    assert issubclass(GaitFileError, SemiQuadError)


def test_json_strict_reader_refuses_what_json_accepts():
    for text, match in (('{"a": 1, "a": 2}', "duplicate key 'a'"), ('{"a": NaN}', "literal NaN"),
                        ('{"a": 1e400}', r"field 'a': expected a finite number, found inf")):
        json.loads(text)  # the standard reader takes all three
        with pytest.raises(GaitFileError, match=match):
            inputs.loads_json(text, source="x.json", error=GaitFileError)


# --- special files: only regular files are opened --------------------------------------------------


class _FifoWatch:
    """Notices whether anything opens a FIFO: a background writer tries a non-blocking open for writing,
    which succeeds only while a reader has it open (and so also releases a reader blocked in open())."""

    def __init__(self, path: Path):
        self.path, self.opened, self._stop = path, False, threading.Event()
        os.mkfifo(path)
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:  # ENXIO: no reader
                continue
            self.opened = True
            os.close(fd)

    def __enter__(self) -> _FifoWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def _library_loaders():
    from semiquad.figures.robustness_figure import FigureError, load_report
    from semiquad.model.urdf_import import UrdfError, read_urdf
    from semiquad.synthesis.identify_targets import IdentifyError, load_problem
    from semiquad.vhc.gaitfile import file_sha256
    from studio.state import SessionError, load_session

    return {
        "robot.toml": (load_params, ParameterError), "gait.json": (load_gait, GaitFileError),
        "targets.toml": (load_problem, IdentifyError), "rec.csv": (load_recording, RecordingError),
        "rec.npz": (load_recording, RecordingError), "robot.urdf": (read_urdf, UrdfError),
        "report.json": (load_report, FigureError), "hashed.toml": (file_sha256, GaitFileError),
        "session.json": (lambda p: load_session(p), SessionError),
    }


@pytest.mark.parametrize("name", sorted(_library_loaders()))
def test_library_loaders_refuse_a_fifo_without_opening_it(name, tmp_path):
    load, err = _library_loaders()[name]
    with _FifoWatch(tmp_path / name) as w:
        with pytest.raises(err, match=r"expected a regular file, found a FIFO \(named pipe\)"):
            load(tmp_path / name)
    assert not w.opened and (tmp_path / name).exists()  # neither opened nor moved aside


def test_library_loaders_refuse_devices_and_folders(tmp_path):
    with pytest.raises(ParameterError, match=r"/dev/zero: robot file: expected a regular file, found a character "
                                             r"device"):
        load_params("/dev/zero")
    with pytest.raises(GaitFileError, match=r"gait file: expected a regular file, found a directory"):
        load_gait(tmp_path)


@pytest.mark.parametrize("argv, target", [
    (["info", "--robot", "{f}"], "x.toml"),
    (["figures", "{d}/out", "--gait", "{f}"], "x.json"),
    (["figures", "{d}/out", "--robustness", "{f}"], "x.json"),
    (["identify", str(ROOT / "assets" / "identify" / "thesis.toml"), "--start-from", "{f}"], "x.toml"),
    (["identify", "{f}"], "x.toml"),
    (["reparam", "{f}", "--no-compare"], "x.csv"),
    (["import", "urdf", "{f}"], "x.urdf"),
])
def test_cli_refuses_a_fifo_input(argv, target, tmp_path, capsys):
    f = tmp_path / target
    with _FifoWatch(f) as w:
        _cli_refuses([a.format(f=f, d=tmp_path) for a in argv], capsys, r"expected a regular file, found a FIFO")
    assert not w.opened


def test_studio_refuses_a_fifo_autosave(tmp_path):
    f = tmp_path / "session.json"
    with _FifoWatch(f) as w:
        r = subprocess.run([sys.executable, "-m", "studio", "--port", "0", "--autosave", str(f)], env=ENV,
                           capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "session.json: expected a regular file to write (or a new name), found a FIFO" in r.stderr
    assert not w.opened and f.is_fifo()


# --- outputs: only regular files are replaced, folders only created when asked ---------------------


def test_atomic_write_refuses_what_is_not_a_regular_file(tmp_path):
    from semiquad.atomic_write import OutputError, atomic_write

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match=r"pipe: expected a regular file to write \(or a new name\), found a FIFO"):
        atomic_write(fifo, "x")
    with pytest.raises(OutputError, match=r"expected a regular file to write .*found a character device"):
        atomic_write("/dev/full", "x")
    with pytest.raises(OutputError, match=r"found a directory"):
        atomic_write(tmp_path, "x")
    with pytest.raises(OutputError, match=r"expected an existing folder .*new, found none"):
        atomic_write(tmp_path / "new" / "f.txt", "x")
    assert fifo.is_fifo() and not (tmp_path / "new").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]
    atomic_write(tmp_path / "new" / "f.txt", "x", make_parents=True)  # asked for
    assert (tmp_path / "new" / "f.txt").read_text() == "x"


@pytest.mark.parametrize("argv", [
    ["export", "urdf", "-o", "{o}"],
    ["import", "urdf", str(ROOT / "tests" / "data" / "missing.urdf"), "-o", "{o}"],
    ["reparam", str(ROOT / "assets" / "recordings" / "vhc_smooth.npz"), "--no-compare", "--order", "2",
     "--no-compare-without-acc", "-o", "{o}"],
])
def test_cli_outputs_refuse_special_files(argv, tmp_path, capsys):
    if "missing.urdf" in argv[2]:
        sq.Robot.load()  # a URDF to import: the shipped robot's
        urdf = tmp_path / "r.urdf"
        urdf.write_text(sq.Robot.load().to_urdf(), encoding="utf-8")
        argv = [*argv[:2], str(urdf), *argv[3:]]
    out = tmp_path / "out"
    os.mkfifo(out)
    reader = os.open(out, os.O_RDONLY | os.O_NONBLOCK)  # a writer's open() would not block: it would write
    try:
        _cli_refuses([a.format(o=out) for a in argv], capsys, r"out: expected a regular file to write")
        assert os.read(reader, 1 << 16) == b""
    finally:
        os.close(reader)
    assert out.is_fifo()
    _cli_refuses([a.format(o=tmp_path / "no" / "such" / "out") for a in argv], capsys,
                 r"expected an existing folder .*such, found none")
    assert not (tmp_path / "no").exists()


# --- numbers a parser cannot hold ------------------------------------------------------------------


def _urdf(**replace: str) -> str:
    text = sq.Robot.load().to_urdf()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("old, new, match", [
    ('<mechanicalReduction>50.0<', '<mechanicalReduction>fifty<',
     r"transmission 'q2_transmission': mechanicalReduction: expected a finite number, found 'fifty'"),
    ('<drake:gear_ratio value="50.0"', '<drake:gear_ratio value="1e200"',
     r"transmission of joint 'q2': expected a gear ratio 0 < x <= 10000, found 1e\+200"),
    ('<drake:rotor_inertia value="2e-07"', '<drake:rotor_inertia value="1e999"',
     r"rotor_inertia: expected a finite number, found '1e999'"),
    ('N_exponent="1.0"', 'N_exponent="1e300"', r"N_exponent: expected 0 <= N_exponent <= 3, found 1e\+300"),
    ('N_exponent="1.0"', 'N_exponent="x"', r"semiquad:model: N_exponent: expected a finite number, found 'x'"),
    ('<mass value="0.5274074"/>', '<mass value="0.5_274074"/>',
     r"'value' expected 1 finite numbers, found '0.5_274074'"),
    ('<mass value="0.5274074"/>', '<mass value="' + "9" * 5000 + '"/>', r"'value' expected 1 finite numbers, found "
     r"'9{60}'\.\.\. \(5000 characters\)"),
])
def test_urdf_numbers_are_checked_where_they_are_read(old, new, match, tmp_path, capsys):
    from semiquad.model.urdf_import import UrdfError, loads_urdf

    text = _urdf(**{old: new})
    with pytest.raises(UrdfError, match=match):
        loads_urdf(text, "robot.urdf")
    f = tmp_path / "robot.urdf"
    f.write_text(text, encoding="utf-8")
    _cli_refuses(["import", "urdf", str(f)], capsys, match)


def test_number_text_is_decimal_and_finite():
    ok = {"1": 1.0, "-1.5e3": -1500.0, ".5": 0.5, " 2 ": 2.0, "+3.": 3.0}
    assert {k: inputs.parse_number(k) for k in ok} == ok
    for bad in ("nan", "inf", "-Infinity", "1e999", "1_0", "0x1", "1e", "", "1+2j", "١", "9" * 65):
        assert inputs.parse_number(bad) is None, bad
    assert inputs.integer_digits(10**400) == "401" and inputs.integer_digits(16**5000) == "about 6021"


def test_target_file_integer_beyond_the_digit_limit(tmp_path, capsys):
    from semiquad.synthesis.identify_targets import IdentifyError, load_problem

    f = tmp_path / "t.toml"
    text = (ROOT / "assets" / "identify" / "thesis.toml").read_text(encoding="utf-8")
    f.write_text(text + "\n[extra]\nx = " + "7" * 5000 + "\n", encoding="utf-8")
    match = r"t.toml: expected numbers within the float range \(at most 4300 digits\), found an integer of 5000"
    with pytest.raises(IdentifyError, match=match):
        load_problem(f)
    _cli_refuses(["identify", str(f)], capsys, match)


def test_csv_cell_beyond_the_line_limit(tmp_path, capsys):
    from semiquad.synthesis.recording import MAX_CSV_LINE

    f = tmp_path / "big.csv"
    head = "t," + ",".join(f"q{i}" for i in range(1, 6))
    f.write_text(head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1," + "1" * 200_000 + ",0.5,2.2,0.6,0.6\n", encoding="utf-8")
    match = rf"big.csv: line 3: expected at most {MAX_CSV_LINE} characters per line, found 200020"  # 4 + 200000 + 16
    with pytest.raises(RecordingError, match=match):
        load_recording(f)
    _cli_refuses(["reparam", str(f), "--no-compare"], capsys, match)


# --- strings: NUL, lone surrogates, control characters ---------------------------------------------


def test_a_nul_byte_in_a_path_is_a_message():
    with pytest.raises(ParameterError, match=r"robot file: expected a file name, found a NUL byte in it"):
        load_params("robot\0.toml")


def test_text_in_a_dict_from_code_is_checked(tmp_path):
    from _support import chain_dict

    from semiquad.model.params import params_from_dict

    d = chain_dict(3)
    d["robot"]["name"] = "arm\x9b31m"  # C1 control: an 8-bit CSI
    with pytest.raises(ParameterError, match=r"mem: field 'robot.name': expected text without control characters"):
        params_from_dict(d, source="mem")
    assert inputs.text_refusal("two\tlines\nof text, ünïcode") is None


def test_gui_text_values_are_text():
    from studio.input_guard import refusal

    assert refusal("gait", "name\x1b[2J") == r"expected text without control characters, found 'name\x1b[2J'"
    assert refusal("gait", "a new name") is None


# --- counts and bounds: the same in the library, the files and the command line --------------------


def test_study_settings_are_bounded_in_the_library():
    pytest.importorskip("mujoco")
    from semiquad.cli import robustness as cli_robustness
    from semiquad.engine import robustness as study
    from semiquad.engine.ideal_study import ideal_tracking_study
    from semiquad.engine.mujoco_plant import EngineError

    for kwargs, match in (({"size": 50.0}, r"size: expected a finite number in \[0, 0.5\], found 50.0"),
                          ({"size": math.nan}, r"size: expected a finite number in \[0, 0.5\], found nan"),
                          ({"seed": -1}, r"seed: expected a whole number in \[0, 4.29497e\+09\], found -1"),
                          ({"push": -1.0}, r"push: expected a finite number in \[0, 100\], found -1.0"),
                          ({"rate": 0.0}, r"rate: expected a finite number in \(0, 100000\], found 0.0"),
                          ({"noise": math.nan}, r"noise: expected a finite number in \[0, 1\], found nan")):
        with pytest.raises(EngineError, match=match):
            study.robustness(2, steps=1, executor="serial", **kwargs)
    with pytest.raises(EngineError, match=r"n: expected a whole number in \[1, 10000\], found 1000000000"):
        ideal_tracking_study(10**9)
    with pytest.raises(EngineError, match=r"workers: expected a whole number of processes 1..256, found -1"):
        study.robustness(1, steps=1, workers=-1)
    assert (cli_robustness.MAX_STUDY_SAMPLES, cli_robustness.MAX_SIZE, cli_robustness.MAX_PUSH,
            cli_robustness.MAX_TERRAIN, cli_robustness.MAX_RATE, cli_robustness.MAX_NOISE) == (
        study.MAX_STUDY_SAMPLES, study.MAX_SIZE, study.MAX_PUSH, study.MAX_TERRAIN, study.MAX_RATE, study.MAX_NOISE)


def test_mujoco_walk_refuses_rate_zero_and_nan_noise():
    pytest.importorskip("mujoco")
    from semiquad.engine import walk_mujoco
    from semiquad.engine.mujoco_plant import EngineError
    from semiquad.walk import design_walk

    plan = design_walk()
    with pytest.raises(EngineError, match=r"expected a rate > 0 \[Hz\] and a noise std >= 0, found 0.0, 0.0"):
        walk_mujoco(plan, 1, rate=0.0)
    with pytest.raises(EngineError, match=r"found 1000.0, nan"):
        walk_mujoco(plan, 1, noise=math.nan)


@pytest.mark.parametrize("line, match", [
    ("starts = 1000000000", r"fit.starts: expected an integer in 1..1000, found 1000000000"),
    ("diff_step = 0.0", r"fit.diff_step: expected a number in \(0, 0.1\], found 0.0"),
    ("diff_step = -1e-6", r"fit.diff_step: expected a number in \(0, 0.1\], found -1e-06"),
    ("spread = -0.7", r"fit.spread: expected a number in \(0, 10\], found -0.7"),
    ("max_nfev = 10000000", r"fit.max_nfev: expected an integer in 1..100000, found 10000000"),
    ("seed = 99999999999", r"fit.seed: expected an integer in 0..4294967295, found 99999999999"),
])
def test_target_file_fit_values_are_bounded(line, match, tmp_path, capsys):
    from semiquad.synthesis.identify_targets import IdentifyError, load_problem

    text = (ROOT / "assets" / "identify" / "thesis.toml").read_text(encoding="utf-8")
    key = line.split(" = ")[0]
    new, n = __import__("re").subn(rf"(?m)^{key} = .*$", line, text, count=1)
    assert n == 1, key
    f = tmp_path / "t.toml"
    f.write_text(new, encoding="utf-8")
    with pytest.raises(IdentifyError, match=match):
        load_problem(f)
    _cli_refuses(["identify", str(f)], capsys, match)


def test_sweep_grid_and_scheduler_are_messages(capsys):
    from semiquad.synthesis.sweep import MAX_DESIGNS, SweepError, grid

    with pytest.raises(SweepError, match=rf"grid: expected at most {MAX_DESIGNS} designs, found 10000 x 10000 = "
                                         r"100000000"):
        grid({"theta0": np.zeros(10_000), "thetap": np.zeros(10_000)})
    _cli_refuses(["sweep", "--param", "theta0=2.8:2.9:10000", "--param", "thetap=2.8:2.9:10000"], capsys,
                 r"grid: expected at most 1000000 designs, found 10000 x 10000 = 100000000")
    _cli_refuses(["sweep", "--param", "theta0=2.8,2.9", "--scheduler", "bogus://x"], capsys,
                 r"--scheduler: expected the address of a running dask.distributed scheduler \(tcp://host:port\), "
                 r"found 'bogus://x'")


# --- restored sessions: the ranges and shapes of an edit; no temporary file outlives a kill ----------


@pytest.mark.parametrize("name", ["phip_shorter_than_phi0.json", "fixed_set_ragged.json", "q_1e300.json"])
def test_studio_restores_nothing_out_of_range_and_starts(name, tmp_path):
    from studio.app import Studio

    f = tmp_path / "session.json"
    shutil.copy(CORPUS / "sessions" / name, f)
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=f, restore="yes", coalesce=0.0, with_controller=False)
    try:
        assert s.state.design == s.state.loaded and s.state.revision == 0 and not f.exists()
        assert next(tmp_path.glob("session.json.corrupt-*")).read_bytes() == (CORPUS / "sessions" / name).read_bytes()
    finally:
        s.close()


def test_stale_autosave_temporaries_are_removed(tmp_path):
    from studio.state import STALE_TEMPORARY_AGE, load_session, write_session

    f = tmp_path / "session.json"
    write_session(f, __import__("studio.design", fromlist=["Design"]).Design.from_document(load_gait()), "t")
    stale = tmp_path / ".session.json.abc123.tmp"  # what a kill -9 mid-write leaves
    stale.write_text('{"sch')
    fresh = tmp_path / ".session.json.def456.tmp"  # another studio's write in progress: kept
    fresh.write_text("{")
    other = tmp_path / ".notes.txt.x.tmp"
    other.write_text("x")
    old = stale.stat().st_mtime - STALE_TEMPORARY_AGE - 10
    os.utime(stale, (old, old))
    os.utime(other, (old, old))
    session, warning = load_session(f)
    assert session is not None and warning is None
    assert sorted(p.name for p in tmp_path.iterdir()) == [".notes.txt.x.tmp", ".session.json.def456.tmp",
                                                         "session.json"]


# --- physically impossible robots ------------------------------------------------------------------


def test_point_masses_are_robots_but_a_massless_last_joint_is_not():
    from _support import chain_dict

    from semiquad.model.params import params_from_dict

    d = chain_dict(3)
    d["links"]["Iy"] = [0.0, 0.0, 0.0]  # point masses off their joints: a regular mass matrix
    d["links"]["s"][1] = 0.0  # a middle link's mass on its joint: the next joints still move mass
    d["motors"]["Ia"] = [0.0, 0.0]
    p = params_from_dict(d, source="points")
    M = sq.Robot(p, compiled=False).mass_matrix(np.array([2.9, 0.4, 0.3]))
    assert np.linalg.eigvalsh(M).min() > 1e-6
    d["links"]["s"][2] = 0.0
    with pytest.raises(ParameterError, match=r"points: field 'links': link 3 \(the last\)"):
        params_from_dict(d, source="points")
    d["motors"]["Ia"] = [0.0, 1e-4]  # a rotor on the last joint turns with it
    assert params_from_dict(d, source="points").n == 3


def test_urdf_links_outside_the_chain_are_refused():
    from semiquad.model.urdf_import import UrdfError, loads_urdf

    loop = ('<link name="a"/><link name="b"/>'
            '<joint name="ab" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/></joint>'
            '<joint name="ba" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 1 0"/></joint>'
            "</robot>")
    text = _urdf(**{"</robot>": loop})
    with pytest.raises(UrdfError, match=r"robot.urdf: links \['a', 'b'\] are not connected to the root link "
                                        r"'ground' \(a detached loop\): expected one tree"):
        loads_urdf(text, "robot.urdf")


# --- the shipped gaits through every command that takes a gait -------------------------------------


def test_figures_of_a_one_segment_gait_on_a_two_link_robot(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli(["figures", str(out), "--gait", str(ROOT / "assets" / "gaits" / "acrobot.json")]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Figure 8 left out: the gait has one segment" in err
    assert "Figures 13-15 left out" in err and "this robot has 2 links" in err
    assert sorted(p.name for p in out.iterdir()) == ["figure7_C1.png", "figure7_C1.svg",
                                                     "figure9_gait_phase_portraits.png",
                                                     "figure9_gait_phase_portraits.svg"]


@pytest.mark.parametrize("gait, links", [("kneed_walker.json", 3), ("acrobot.json", 2)])
def test_ideal_study_of_the_shipped_small_robots(gait, links, capsys):
    assert cli(["robustness", "--ideal", "--samples", "2", "--gait", str(ROOT / "assets" / "gaits" / gait)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 robots, size +-10 %") and "seed 0: " in out and "seed 1: " in out
    from semiquad.engine.robustness import draw_samples

    s = draw_samples(1, size=0.1, links=links)[0]
    assert len(s.m) == len(s.l) == links
    assert draw_samples(1, size=0.1)[0].m == draw_samples(1, size=0.1, links=5)[0].m  # the 5-link study unchanged


def test_mujoco_study_says_it_takes_no_gait(capsys):
    _cli_refuses(["robustness", "--samples", "1", "--gait", str(ROOT / "assets" / "gaits" / "acrobot.json")], capsys,
                 r"--gait and --robot choose the design of --ideal only")
