"""Fuzzing of the file readers with corrupted and truncated files.

Hypothesis derives files from valid ones (truncation, overwritten bytes, inserted bytes,
nasty tokens in place of fields, dropped or repeated lines). A reader must return a
well-formed :class:`~myochain.io.Recording` (or parameters) or raise an exception that
subclasses ValueError or TypeError; OSError only for a missing file. The C3D reader runs
its native library (ezc3d), so it is fuzzed in a separate worker process with a timeout:
a crash or a hang fails the example instead of the whole test run.
"""

from __future__ import annotations

import json
import select
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from myochain import MuscleParameters, Recording, read_recording, write_csv
from myochain.io import MarkerMap, read_json, read_parameters, read_trc

DATA = Path(__file__).parent / "data"
TOKENS = [
    "",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "-0",
    "1e-400",
    "abc",
    '"',
    ",",
    "\t",
    "\x00",
    " ",
    "0x10",
    "1_0",
    "\ufeff",
    "é",
    "[",
    "{",
    "}",
    "]",
    "null",
    "true",
    '""',
]
FUZZ = settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
#: No shrinking phase: every example costs at most one reader call (bounded time in CI).
FUZZ_NOSHRINK = settings(FUZZ, phases=[Phase.explicit, Phase.generate])


@st.composite
def corrupt_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """Truncate, overwrite or insert bytes of ``data``."""
    kind = draw(st.sampled_from(["truncate", "overwrite", "insert", "both"]))
    b = bytearray(data)
    if kind in ("truncate", "both"):
        b = b[: draw(st.integers(0, len(b)))]
    if kind in ("overwrite", "both") and b:
        for pos, val in draw(
            st.lists(
                st.tuples(st.integers(0, len(b) - 1), st.integers(0, 255)), min_size=1, max_size=8
            )
        ):
            b[pos] = val
    if kind == "insert":
        pos = draw(st.integers(0, len(b)))
        b[pos:pos] = draw(st.binary(min_size=1, max_size=16))
    return bytes(b)


@st.composite
def corrupt_text(draw: st.DrawFn, text: str, seps: str = ",\t") -> bytes:
    """Token-level damage to a text format, or byte-level damage to its encoding."""
    if draw(st.booleans()):
        return draw(corrupt_bytes(text.encode("utf-8")))
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["field", "drop", "repeat", "swap"]))
        i = draw(st.integers(0, len(lines) - 1))
        if op == "field":
            sep = next((s for s in seps if s in lines[i]), seps[0])
            cells = lines[i].split(sep)
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(st.sampled_from(TOKENS) | st.text(max_size=6))
            lines[i] = sep.join(cells)
        elif op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "repeat":
            lines.insert(i, lines[i])
        else:
            k = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[k] = lines[k], lines[i]
    return "\n".join(lines).encode("utf-8", "surrogatepass")


def _check_recording(rec: Recording) -> None:
    """What a reader may return: 1-D time, columns of its length, NaN but no inf."""
    assert isinstance(rec, Recording)
    assert rec.t.ndim == 1
    assert np.all(np.isfinite(rec.t))
    for name, col in rec.columns.items():
        assert col.shape == rec.t.shape, name
        assert not np.isinf(col).any(), name


def _read_or_refuse(reader, path: Path):
    try:
        return reader(path)
    except (ValueError, TypeError) as exc:
        assert str(exc), f"{type(exc).__name__} without a message"
        return None


# -- CSV recordings -----------------------------------------------------------------------
def _csv_text() -> str:
    t = np.arange(6) * 1e-3
    table = {"t": t, **{f"x{k}": -1e-3 * k * t for k in range(5)}, "P_ext": 30.0 * (t > 2e-3)}
    table["emg1"] = np.where(t > 3e-3, np.nan, 0.5)
    import io

    buf = io.StringIO()
    buf.write("# units: SI\n")
    cols = list(table)
    buf.write(",".join(cols) + "\n")
    for k in range(t.size):
        buf.write(
            ",".join("" if np.isnan(table[c][k]) else repr(float(table[c][k])) for c in cols) + "\n"
        )
    return buf.getvalue()


CSV_TEXT = _csv_text()


@FUZZ
@given(blob=corrupt_text(CSV_TEXT))
def test_fuzz_csv_recording(tmp_path, blob: bytes) -> None:
    path = tmp_path / "r.csv"
    path.write_bytes(blob)
    rec = _read_or_refuse(read_recording, path)
    if rec is not None:
        _check_recording(rec)
        _read_or_refuse(lambda p: rec.dt, path)  # the grid check refuses cleanly too


def test_write_csv_refuses_line_breaks_in_names(tmp_path) -> None:
    """A name with a line break would split the header row (found by the round trip)."""
    with pytest.raises(ValueError, match="line breaks"):
        write_csv(tmp_path / "r.csv", {"t": [0.0], "a\rb": [1.0]})
    assert not (tmp_path / "r.csv").exists()


def test_csv_fuzz_seed_is_valid(tmp_path) -> None:
    """The uncorrupted seed file reads (so the fuzzing starts from a valid file)."""
    path = tmp_path / "r.csv"
    path.write_text(CSV_TEXT)
    rec = read_recording(path, require=["x0", "P_ext"])
    assert len(rec) == 6 and np.isnan(rec["emg1"][-1])


@settings(max_examples=60)
@given(
    cols=st.dictionaries(
        # the reader strips blanks around header names; write_csv refuses line breaks
        st.text(st.characters(blacklist_categories=["Cs"]), min_size=1, max_size=5).filter(
            lambda s: s.strip() == s and s != "t" and "\n" not in s and "\r" not in s
        ),
        st.lists(st.floats(allow_infinity=False, width=64), min_size=3, max_size=3),
        max_size=4,
    ),
    metadata=st.dictionaries(
        st.text(st.characters(blacklist_categories=["Cs"]), max_size=4),
        st.text(st.characters(blacklist_categories=["Cs"]), max_size=8),
        max_size=3,
    ),
)
def test_csv_write_read_round_trip(tmp_path_factory, cols, metadata) -> None:
    """Reference: the values written; any column name that survives the CSV dialect and any
    finite float (full precision) or NaN must come back unchanged, whatever the metadata
    (line breaks in a value once ended the comment and broke the file)."""
    path = tmp_path_factory.mktemp("rt") / "r.csv"
    table = {"t": [0.0, 0.1, 0.2], **cols}
    write_csv(path, table, metadata=metadata)
    rec = read_recording(path)
    assert rec.keys() == list(table)
    for name, values in cols.items():
        np.testing.assert_array_equal(rec[name], np.asarray(values, dtype=float))


# -- JSON parameters ------------------------------------------------------------------------
PARAMS_TEXT = json.dumps(MuscleParameters.paper().to_dict(), indent=1)


@FUZZ
@given(blob=corrupt_text(PARAMS_TEXT, seps=",:"))
def test_fuzz_parameter_json(tmp_path, blob: bytes) -> None:
    path = tmp_path / "p.json"
    path.write_bytes(blob)
    p = _read_or_refuse(MuscleParameters.load, path)
    if p is not None:
        for arr in (p.K, p.L, p.m):
            assert arr.shape == (5,) and np.all(np.isfinite(arr)) and np.all(arr > 0)


@FUZZ
@given(blob=corrupt_text(PARAMS_TEXT, seps=",:"))
def test_fuzz_read_parameters(tmp_path, blob: bytes) -> None:
    """The same corruptions through :func:`myochain.io.read_parameters`."""
    path = tmp_path / "p.json"
    path.write_bytes(blob)
    p = _read_or_refuse(read_parameters, path)
    if p is not None:
        assert np.all(p.K > 0) and np.all(p.L > 0) and np.all(p.m > 0)


@pytest.mark.parametrize(
    ("reader", "text"),
    [
        pytest.param(MuscleParameters.load, "[" * 100_000 + "]" * 100_000, id="load-deep"),
        pytest.param(
            read_parameters,
            "[" * 100_000 + "]" * 100_000,
            id="read_parameters-deep",
        ),
        pytest.param(
            read_json,
            b"\xff\xfe{}",
            id="read_json-binary",
        ),
        pytest.param(
            read_json,
            '{"real": "a", "imag": "b"}',
            id="read_json-complex-strings",
        ),
    ],
)
def test_json_readers_pathological_files(tmp_path, reader, text) -> None:
    path = tmp_path / "p.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises((ValueError, TypeError)) as info:
        reader(path)
    assert str(path) in str(info.value)


# -- TRC --------------------------------------------------------------------------------------
TRC_TEXT = (DATA / "muscle_markers.trc").read_text()
TRC_MAP = MarkerMap("INS", "B1", "B2", "B3", "B4", origin="ORI")


@FUZZ
@given(blob=corrupt_text(TRC_TEXT, seps="\t"), mapped=st.booleans())
def test_fuzz_trc(tmp_path, blob: bytes, mapped: bool) -> None:
    path = tmp_path / "m.trc"
    path.write_bytes(blob)
    rec = _read_or_refuse(lambda p: read_trc(p, TRC_MAP if mapped else None), path)
    if rec is not None:
        _check_recording(rec)


def test_trc_fuzz_seed_is_valid() -> None:
    rec = read_trc(DATA / "muscle_markers.trc", TRC_MAP)
    assert len(rec) == 5 and "x4" in rec


# -- C3D (native reader: in a worker process) ------------------------------------------------
WORKER = textwrap.dedent(
    """
    import json, resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
    import numpy as np
    from myochain.io import MarkerMap, read_c3d
    MAP = MarkerMap("INS", "B1", "B2", "B3", "B4", origin="ORI")
    print("ready", flush=True)
    for line in sys.stdin:
        path, mapped = json.loads(line)
        try:
            rec = read_c3d(path, MAP if mapped else None, {"P_ext": "Force"} if mapped else None)
            bad = [n for n, c in rec.columns.items() if c.shape != rec.t.shape or np.isinf(c).any()]
            out = {"outcome": "ok", "frames": len(rec), "bad_columns": bad,
                   "t_finite": bool(np.isfinite(rec.t).all())}
        except (ValueError, TypeError) as exc:
            out = {"outcome": "refused", "type": type(exc).__name__, "message": str(exc)}
        except BaseException as exc:
            out = {"outcome": "crash", "type": type(exc).__name__, "message": str(exc)}
        print(json.dumps(out), flush=True)
    """
)


class C3DWorker:
    """A long-lived child running read_c3d; restarted after a crash or a hang."""

    def __init__(self, timeout: float = 5.0) -> None:
        self.timeout = timeout
        self.proc: subprocess.Popen | None = None

    def _start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert self._readline(60.0) == "ready"

    def _readline(self, timeout: float) -> str | None:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            return None
        return self.proc.stdout.readline().strip() or None

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc.stdin.close()
            self.proc.stdout.close()
            self.proc = None

    def read(self, path: Path, mapped: bool) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.proc.stdin.write(json.dumps([str(path), mapped]) + "\n")
        self.proc.stdin.flush()
        line = self._readline(self.timeout)
        if line is None:
            try:
                code = self.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                code = None
            self.stop()
            what = "hang" if code is None else f"died with status {code}"
            return {"outcome": what}
        return json.loads(line)


@pytest.fixture(scope="module")
def c3d_worker():
    worker = C3DWorker()
    yield worker
    worker.stop()


@pytest.fixture(scope="module")
def c3d_bytes(tmp_path_factory) -> bytes:
    """A small valid C3D (6 markers, 8 frames at 100 Hz, 2 analog channels at 1 kHz)."""
    import ezc3d

    rng = np.random.default_rng(0)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("INS", "B1", "B2", "B3", "B4", "ORI")
    c.add_parameter("POINT", "UNITS", ["mm"])
    pts = np.ones((4, 6, 8))
    pts[:3] = 100.0 * rng.standard_normal((3, 6, 8))
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Force", "EMG1")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "mV")
    c["data"]["analogs"] = rng.standard_normal((1, 2, 80))
    path = tmp_path_factory.mktemp("c3d") / "ok.c3d"
    c.write(str(path))
    return path.read_bytes()


def _c3d_layout(data: bytes) -> tuple[int, int]:
    """Byte offsets of the parameter section and of the data section (C3D header)."""
    param_start = (data[0] - 1) * 512
    data_start = (int.from_bytes(data[16:18], "little") - 1) * 512
    return param_start, data_start


def test_c3d_seed_is_valid(c3d_worker, c3d_bytes, tmp_path) -> None:
    path = tmp_path / "ok.c3d"
    path.write_bytes(c3d_bytes)
    out = c3d_worker.read(path, True)
    assert out == {"outcome": "ok", "frames": 8, "bad_columns": [], "t_finite": True}


@pytest.mark.parametrize(
    ("where", "offset"),
    [
        pytest.param("param", 8, id="param+8-segfault"),
        pytest.param("param", 223, id="param+223-hang"),
        pytest.param("data", 512, id="data+512-short"),
        pytest.param("data", 1000, id="data+1000-short"),
    ],
)
def test_truncated_c3d_is_refused(c3d_worker, c3d_bytes, tmp_path, where, offset) -> None:
    """A C3D file cut inside its parameter or data section must be refused (RecordingError),
    not crash the process, hang, or lose frames silently (the header says 8 frames).

    Found by this suite: before the header check in read_c3d, ezc3d segfaulted (param+8),
    looped forever (param+223) or returned 2 or 5 of the 8 frames without an error."""
    param_start, data_start = _c3d_layout(c3d_bytes)
    cut = (param_start if where == "param" else data_start) + offset
    assert cut < len(c3d_bytes)
    path = tmp_path / "cut.c3d"
    path.write_bytes(c3d_bytes[:cut])
    out = c3d_worker.read(path, False)
    assert out["outcome"] == "refused" and out["type"] == "RecordingError", out


@FUZZ_NOSHRINK
@given(data=st.data(), mapped=st.booleans())
def test_fuzz_c3d(c3d_worker, c3d_bytes, tmp_path, data, mapped: bool) -> None:
    blob = data.draw(corrupt_bytes(c3d_bytes))
    path = tmp_path / "x.c3d"
    path.write_bytes(blob)
    out = c3d_worker.read(path, mapped)
    assert out["outcome"] in ("ok", "refused"), out
    if out["outcome"] == "ok":
        assert out["bad_columns"] == [] and out["t_finite"], out


# -- arguments of the Python API ------------------------------------------------------------
junk = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats()
    | st.complex_numbers()
    | st.text(max_size=5)
    | st.binary(max_size=5),
    lambda children: (
        st.lists(children, max_size=6)
        | st.dictionaries(st.text(max_size=4), children, max_size=3)
        | st.tuples(children, children)
    ),
    max_leaves=12,
)
arrays = st.sampled_from(
    [
        np.arange(5.0),
        np.ones((2, 3)),
        np.array([np.nan, 1.0]),
        np.array([], dtype=float),
        np.array([1 + 1j, 2.0]),
        np.array(["a", "b"]),
        np.array([0.0, 1.0, 1.0]),
        np.zeros(10),
    ]
)


@settings(max_examples=300)
@given(
    t=junk | arrays,
    inputs=junk
    | st.dictionaries(st.sampled_from(["P_ext", "P1", "P11", "x0", "P4"]), junk | arrays),
    initial_state=junk | arrays,
)
def test_fuzz_simulate_arguments(t, inputs, initial_state) -> None:
    """Any argument: a result or a ValueError/TypeError with a message."""
    from myochain import simulate

    try:
        simulate(FUZZ_MUSCLE, t, inputs, initial_state=initial_state)
    except (ValueError, TypeError) as exc:
        assert str(exc)


@settings(max_examples=300)
@given(K=junk | arrays, L=junk | arrays, m=junk | arrays)
def test_fuzz_parameter_arguments(K, L, m) -> None:
    try:
        p = MuscleParameters(K=K, L=L, m=m)
    except (ValueError, TypeError) as exc:
        assert str(exc)
    else:
        assert all(np.all(np.isfinite(a)) and np.all(a > 0) for a in (p.K, p.L, p.m))


def _fuzz_muscle():
    from myochain import Muscle

    return Muscle()


FUZZ_MUSCLE = _fuzz_muscle()
