"""Regenerate the bad-input corpus from the shipped files: ``python tests/bad_inputs/make_corpus.py``.

Each file is a small, named mutation of a shipped robot, gait, recording or autosave; the message
each must produce is in tests/test_bad_inputs.py (EXPECTED). Large inputs (an NPZ inflating to
hundreds of MB, files over the size limits) are built at test time instead of committed.
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
ROBOT = (ROOT / "assets" / "robots" / "semiquad.toml").read_text(encoding="utf-8")
GAIT = json.loads((ROOT / "assets" / "gaits" / "thesis_balanced.json").read_text(encoding="utf-8"))


def _write(rel: str, data: str | bytes) -> None:
    p = HERE / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


def _robot_value(key: str, value: str) -> str:
    out, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", ROBOT, count=1)
    assert n == 1, key
    return out


def _links_array(key: str, index: int, value: str, text: str = ROBOT) -> str:
    m = re.search(rf"(?ms)^{key} = \[\n(.*?)\]", text)
    rows = m.group(1).splitlines()
    rows[index] = f"    {value},"
    return text[: m.start(1)] + "\n".join(rows) + "\n" + text[m.end(1):]


def robots() -> None:
    _write("robots/limit_section.toml", ROBOT.replace("[limits]", "[limit]"))
    _write("robots/unknown_key.toml", ROBOT.replace("\nIy = [", "\nIyy = ["))
    _write("robots/unknown_section.toml", ROBOT + "\n[motor]\nIa = [1e-5]\n")
    _write("robots/gyration_568m.toml", _links_array("Iy", 2, "1.0e6"))
    _write("robots/g_zero.toml", _robot_value("g", "0.0"))
    _write("robots/g_negative.toml", _robot_value("g", "-9.81"))
    _write("robots/mass_1e300.toml", _links_array("m", 2, "1e300"))
    _write("robots/n_exponent_1000.toml", _robot_value("N_exponent", "1000"))
    _write("robots/length_1e200.toml", _links_array("l", 2, "1e200"))
    _write("robots/g_nan.toml", _robot_value("g", "nan"))
    _write("robots/non_utf8.toml", ROBOT.replace('name = "SemiQuad"', 'name = "SemiQuad \xe9"').encode("latin-1"))
    _write("robots/deep_nesting.toml", "[robot]\nx = " + "[" * 3000 + "]" * 3000 + "\n")
    l13 = ", ".join(["0.1"] * 13)
    _write("robots/links_13.toml", "[robot]\ng = 9.81\nN = 50.0\nN_exponent = 1\n[links]\n"
           f"l = [{l13}]\ns = [{l13}]\nm = [{l13}]\nIy = [{l13}]\n[motors]\nIa = [{', '.join(['0.0'] * 12)}]\n")
    # integers no parser can hold as text (decimal beyond Python's 4300 digits) or as a float (hex)
    _write("robots/integer_5000_digits.toml", _robot_value("N", "1" + "0" * 4999))
    _write("robots/hex_integer_5000_digits.toml", _robot_value("N", "0x" + "f" * 5000))
    # the last link with its COM on its joint (s measured from the knee), no inertia, no rotor:
    # nothing turns with the last joint, the mass matrix is singular
    _write("robots/singular_mass_matrix.toml",
           _links_array("Ia", 3, "0.0", _links_array("Iy", 4, "0.0", _links_array("s", 4, "0.0"))))
    # an ANSI escape in the name (`semiquad info` and the studio would print it to the terminal)
    _write("robots/name_ansi_escape.toml", ROBOT.replace('name = "SemiQuad"', 'name = "Semi\\u001b[2J\\u001b[31mQuad"'))


def _gait(edit) -> str:
    g = json.loads(json.dumps(GAIT))
    edit(g)
    return json.dumps(g, indent=1)


def gaits() -> None:
    _write("gaits/units_deg.json", _gait(lambda g: g["units"].update(angle="deg")))
    _write("gaits/units_unknown.json", _gait(lambda g: g["units"].update(mass="kg")))
    text = json.dumps(GAIT, indent=1).replace('"mu": 0.6,', '"mu": 0.6,\n "mu": 0.01,')
    _write("gaits/duplicate_mu.json", text)
    _write("gaits/mu_1e308.json", _gait(lambda g: g.update(mu=1e308)))
    _write("gaits/mu_infinity.json", json.dumps(GAIT).replace('"mu": 0.6', '"mu": Infinity'))
    _write("gaits/mu_huge_integer.json", json.dumps(GAIT).replace('"mu": 0.6', '"mu": 1' + "0" * 400))
    _write("gaits/phase_variable.json", _gait(lambda g: g.update(phase_variable="q9")))

    def poly(g):
        g["sets"][0] = {"name": "C1", "kind": "polynomial", "phase": "q1",
                        "coefficients": [[1.0, 0.0], [1e300, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]}
    _write("gaits/coefficient_1e300.json", _gait(poly))
    _write("gaits/coefficient_string.json",
           _gait(lambda g: g["sets"][1]["coefficients"][1].__setitem__(0, "6.5")))
    _write("gaits/deep_nesting.json", "[" * 100000 + "]" * 100000)
    _write("gaits/non_utf8.json", json.dumps(GAIT).replace('"thesis balanced gait"', '"gait \xff"').encode("latin-1"))
    _write("gaits/unknown_top_field.json", _gait(lambda g: g.update(segmentz=[])))
    _write("gaits/too_many_sets.json",
           _gait(lambda g: g.update(sets=[dict(g["sets"][0], name=f"S{i}") for i in range(40)])))
    _write("gaits/theta0_1e200.json", _gait(lambda g: g["sets"][0].update(theta0=1e200)))
    _write("gaits/links_1.json", _gait(lambda g: g["robot"].update(links=1)))
    _write("gaits/robot_file_nul.json", _gait(lambda g: g["robot"].update(file="../robots/semi\0quad.toml")))
    # a lone surrogate: valid JSON, but no UTF-8 writer (matplotlib, print) can encode it
    _write("gaits/name_lone_surrogate.json", json.dumps(GAIT).replace('"thesis balanced gait"', '"gait \\ud800"'))
    _write("gaits/set_name_lone_surrogate.json", json.dumps(GAIT).replace('"C2"', '"C\\udc80"'))
    _write("gaits/mu_integer_5000_digits.json", json.dumps(GAIT).replace('"mu": 0.6', '"mu": 1' + "0" * 4999))


def _npz(**arrays) -> bytes:
    b = io.BytesIO()
    np.savez_compressed(b, **arrays)
    return b.getvalue()


def recordings() -> None:
    t = np.linspace(0.0, 1.0, 60)
    q = np.column_stack([2.9 + 0.1 * np.sin(3 * t)] + [np.full_like(t, c) for c in (0.5, 2.2, 0.6, 0.6)])
    dq = np.gradient(q, t, axis=0)
    _write("recordings/string_time.npz", _npz(t=t.astype(str), q=q, dq=dq, ddq=dq))
    _write("recordings/complex.npz", _npz(t=t, q=q + 1e-3j, dq=dq, ddq=dq))
    _write("recordings/bool_time.npz", _npz(t=np.ones(60, bool), q=q, dq=dq, ddq=dq))
    _write("recordings/wrong_shape.npz", _npz(t=t, q=q[:, :3], dq=dq[:, :3], ddq=dq[:, :3]))
    _write("recordings/not_a_zip.npz", b"PK\x03\x04 this is not an archive")
    head = "t," + ",".join(f"q{i}" for i in range(1, 6))
    _write("recordings/two_rows.csv", head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1,2.91,0.5,2.2,0.6,0.6\n")
    # positions constant while the velocities claim motion: the phase cannot advance
    cols = ["t"] + [f"{p}q{i}" for p in ("", "d", "dd") for i in range(1, 6)]
    rows = [[float(tk)] + [2.9, 0.5, 2.2, 0.6, 0.6] + [1.0] * 5 + [0.0] * 5 for tk in t]
    _write("recordings/constant_columns.csv",
           ",".join(cols) + "\n" + "\n".join(",".join(repr(v) for v in r) for r in rows) + "\n")
    _write("recordings/complex_cell.csv", head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1,1+2j,0.5,2.2,0.6,0.6\n")
    # numbers float() takes but a recording does not hold: underscores, a bare exponent past the float range
    _write("recordings/underscore_cell.csv", head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1,2_9,0.5,2.2,0.6,0.6\n")
    _write("recordings/exponent_overflow.csv", head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1,1e999,0.5,2.2,0.6,0.6\n")
    # a carriage return inside an unquoted cell (csv refuses it in its own words)
    _write("recordings/carriage_return.csv", head + "\n0.0,2.9,0.5,2.2,0.6,0.6\n0.1,2.9\r1,0.5,2.2,0.6,0.6\n")


def sessions() -> None:
    from semiquad.vhc.gaitfile import load_gait
    from studio.design import Design

    design = Design.from_document(load_gait()).to_json()

    def session(**kw) -> dict:
        d = {"schema": "semiquad.studio-session", "schema_version": 1, "saved_at": 1.7e9,
             "source": "shipped gait", "design": json.loads(json.dumps(design))}
        d.update(kw)
        return d

    _write("sessions/bad_json.json", json.dumps(session())[:-40])
    _write("sessions/saved_at_yesterday.json", json.dumps(session(saved_at="yesterday")))
    _write("sessions/saved_at_1e300.json", json.dumps(session(saved_at=1e300)))
    s = session()
    s["design"]["sets"][0]["theta0"] = float("nan")
    _write("sessions/nan_in_design.json", json.dumps(s))
    s = session()
    s["design"]["mu"] = "0.6"
    _write("sessions/mu_string.json", json.dumps(s))
    s = session()
    s["design"]["segments"][0]["mirrored"] = "no"
    _write("sessions/mirrored_string.json", json.dumps(s))
    s = session()
    s["design"]["mu"] = -1.0
    _write("sessions/mu_negative.json", json.dumps(s))
    _write("sessions/deep_nesting.json", "[" * 50000 + "]" * 50000)
    _write("sessions/non_utf8.json", b'{"schema": "\xff"}')
    s = session()
    s["design"]["name"] = "gait \x1b[31m"
    _write("sessions/name_ansi_escape.json", json.dumps(s))
    # a restore takes the same ranges and shapes as a slider edit
    s = session()
    s["design"]["sets"][0]["phip"] = s["design"]["sets"][0]["phip"][:2]
    _write("sessions/phip_shorter_than_phi0.json", json.dumps(s))
    s = session()
    s["design"]["fixed_sets"] = [{"name": "P1", "phase": "q1", "coefficients": [[1.0, 0.0]] * 4 + [[0.5]]}]
    _write("sessions/fixed_set_ragged.json", json.dumps(s))
    for key, value in (("Q", 1e300), ("perturbation", -1e300), ("mu", 1e300)):
        s = session()
        s["design"][key] = value
        _write(f"sessions/{key.lower()}_{value:g}.json".replace("+", ""), json.dumps(s))
    s = session()
    s["design"]["sets"][0]["theta0"] = 1e300
    _write("sessions/theta0_1e300.json", json.dumps(s))


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(ROOT))
    robots()
    gaits()
    recordings()
    sessions()
