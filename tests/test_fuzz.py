"""The contract of every entry point, fuzzed (Hypothesis): a result, or one line naming
what is at fault with a non-zero exit; never a traceback, a hang, a non-finite number
reported as a result, or a half-written folder (issue 21).

Hypothesis draws the inputs (``tests/fuzz_strategies.py``): scenario overrides, scenario,
sweep and fit files through the command line, records in every format the reader takes,
stepper calls, the explorer's HTTP API. Each property is bounded (a few dozen examples of
runs of a millisecond, on loops the suite compiles anyway) and derandomized, so that the
suite stays reproducible and short; CONTRIBUTING.md says how to draw many more.
"""

import http.client
import io
import json
import math
import os
import sys
import threading
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import tomli_w
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

import ehsa
from ehsa.core.stepping import LOOP_MEMORY
from tests import fuzz_strategies as fs
from tests.test_measurement import write_mat73

#: How many times its examples each property draws (EHSA_FUZZ_SCALE=20 for a longer hunt).
SCALE = float(os.environ.get("EHSA_FUZZ_SCALE", "1"))


def budget(examples: int) -> settings:
    """The settings of a property of ``examples`` examples (times :data:`SCALE`), on the
    profile loaded (tests/conftest.py: ``ehsa-fuzz``, or ``--hypothesis-profile``)."""
    return settings(max_examples=max(1, round(examples * SCALE)))


QUICK = {"solver.duration": 1e-3}


#: What pydantic names in an error's location or message, which a user's key is not.
SCHEMA_WORDS = ("function-after", "tagged-union", "instance of", "dict[str", ".str = ", ".float = ")


def one_line(message: str) -> str:
    """``message``, checked to be one line of a refusal, not a traceback, in the
    file's words (not the schema's)."""
    event("refused")
    assert message.strip(), "an empty message"
    assert "\n" not in message.strip(), message
    assert "Traceback" not in message, message
    assert not any(word in message for word in SCHEMA_WORDS), message
    return message


def names_a_key(message: str, keys) -> bool:
    """Whether ``message`` names one of the ``keys`` given, its table, or the scenario key
    a constraint between keys asks to change (``solver.dt`` below the stability limit)."""
    given = {str(key) for key in keys} | {str(key).split(".")[0] for key in keys}
    quoted = {repr(str(key)) for key in keys}
    named = quoted | (given - {""}) | set(fs.SERVO_KEYS) | set(fs.MECHANISM_KEYS)
    return any(name in message for name in named) or message.startswith("overrides")


def finite_result(result) -> None:
    """A result reports only finite numbers: its traces and its metrics."""
    event("result")
    for name, trace in result.channels.items():
        assert np.all(np.isfinite(trace)), name
    for name, value in result.metrics.items():
        assert value is None or math.isfinite(value), (name, value)


# ------------------------------------------------------------ (a) overrides
@budget(500)
@given(
    case=st.sampled_from([("pcomg2", fs.SERVO_KEYS), ("pcarg2-ls", fs.SERVO_KEYS)]).flatmap(
        lambda c: st.tuples(st.just(c[0]), fs.overrides(c[1], max_size=3))
    )
    | st.tuples(st.just("coulomb-oscillator"), fs.overrides(fs.MECHANISM_KEYS, max_size=3))
)
@example(case=("pcomg2", {"friction.static_force": math.nan}))
@example(case=("pcomg2", {"friction": {"model": {"deeper": [1]}}}))
@example(case=("pcomg2", {"command.kind": "table", "command.times": [0, 1e-3], "command.values": [0, 1e-4]}))
def test_an_override_loads_a_scenario_or_is_one_line_naming_its_key(tmp_path_factory, case):
    """And the scenario loaded, written as TOML, reads back as itself."""
    preset, overrides = case
    try:
        scenario = ehsa.load_scenario(preset, overrides)
    except ehsa.ScenarioError as error:
        message = one_line(str(error))
        assert names_a_key(message, overrides), (message, overrides)
        return
    values = [v for table in scenario.to_dict().values() if isinstance(table, dict) for v in table.values()]
    numbers = [v for v in values if isinstance(v, float)]
    assert all(math.isfinite(v) for v in numbers), scenario.to_dict()
    event("result")
    path = tmp_path_factory.mktemp("resolved") / "case.toml"
    path.write_text(scenario.to_toml())
    assert ehsa.load_scenario(path).to_dict() == scenario.to_dict()


@budget(300)
@given(overrides=fs.numeric_overrides(max_size=3))
def test_a_run_of_numbers_near_their_defaults_is_finite_or_one_line(overrides):
    try:
        scenario = ehsa.load_scenario("pcomg2", {**QUICK, **overrides})
    except ehsa.ScenarioError as error:
        assert names_a_key(one_line(str(error)), overrides), (str(error), overrides)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ehsa.StabilityWarning)
        try:
            result = ehsa.simulate(scenario)
        except ehsa.ScenarioError as error:
            one_line(str(error))
            return
    finite_result(result)


# ------------------------------------------------------------ (c) records
def write_record(path: Path, names: list[str], columns: list[list], mat73: bool = False) -> None:
    """The columns as a file of ``path``'s format: CSV text as a hand or a logger writes
    it, Parquet through pyarrow (text columns as text), MAT through scipy or, with
    ``mat73``, as MATLAB's v7.3 HDF5 (numbers only)."""
    if path.suffix == ".csv":
        lines = [",".join(names)] + [",".join(str(c) for c in row) for row in zip(*columns)]
        path.write_text("\n".join(lines) + "\n")
    elif path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = [
            pa.array([str(c) for c in column])
            if any(isinstance(c, str) for c in column)
            else pa.array(column, pa.float64())
            for column in columns
        ]
        pq.write_table(pa.Table.from_arrays(arrays, names=names), path)
    else:
        import scipy.io

        content = {}
        for name, column in zip(names, columns):
            if name.isidentifier():  # a MAT variable is an identifier, and named once
                content[name] = np.array([c if isinstance(c, float) else np.nan for c in column])
        if mat73:
            write_mat73(path, content)
        else:
            scipy.io.savemat(path, content)


def check_measurement(m) -> None:
    """A measurement holds finite, strictly increasing times and a finite value of
    each channel at each."""
    event("result")
    assert m.t.size >= 2 and np.all(np.isfinite(m.t)) and np.all(np.diff(m.t) > 0)
    for name, values in m.channels.items():
        assert values.shape == m.t.shape and np.all(np.isfinite(values)), name


@budget(400)
@given(
    table=fs.record_tables(),
    suffix=st.sampled_from([".csv", ".csv", ".parquet", ".mat", "v7.3"]),
    columns=st.none()
    | st.dictionaries(
        st.sampled_from(["t", "com", "xj", "p12", "bogus"]),
        st.sampled_from(["time_s", "pos_mm", "", " t ", "t"])
        | st.fixed_dictionaries({"name": st.sampled_from(["time_s", "pos_mm", "xj"]), "scale": fs.any_float}),
        max_size=2,
    ),
    drop_nan=st.booleans(),
)
def test_a_record_reads_as_a_measurement_or_is_one_line_naming_the_file(
    tmp_path_factory, table, suffix, columns, drop_nan
):
    names, values = table
    path = tmp_path_factory.mktemp("record") / ("record.mat" if suffix == "v7.3" else f"record{suffix}")
    write_record(path, names, values, mat73=suffix == "v7.3")
    try:
        m = ehsa.read_measurement(path, columns, drop_nan=drop_nan)
    except ehsa.ScenarioError as error:
        message = one_line(str(error))
        assert str(path) in message or message.startswith("columns"), message
        return
    check_measurement(m)


@budget(150)
@given(content=st.binary(max_size=200), suffix=st.sampled_from([".csv", ".parquet", ".mat"]))
@example(content=b"t,xj\n0,1\n1,2\n", suffix=".mat")
@example(content=b"\x80\n", suffix=".csv")  # a header that is not UTF-8: was a UnicodeDecodeError
@example(content=b"PAR1" + b"\0" * 40 + b"PAR1", suffix=".parquet")
def test_a_garbage_file_is_one_line(tmp_path_factory, content, suffix):
    path = tmp_path_factory.mktemp("garbage") / f"record{suffix}"
    path.write_bytes(content)
    try:
        check_measurement(ehsa.read_measurement(path))
    except ehsa.ScenarioError as error:
        assert str(path) in one_line(str(error))


#: A uniform record of a step command, 3 ms at 0.1 ms: what the hostile rows are set into.
BENCH_T = np.arange(31) * 1e-4
BENCH = {"t": BENCH_T, "com": np.where(BENCH_T >= 5e-4, 1e-4, 0.0), "xj": np.zeros(31)}


@budget(200)
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(["t", "com", "xj"]), st.integers(0, 30), fs.near(1e-4)), max_size=3
    ),
    hold=fs.mostly(
        st.sampled_from(["steps", "linear", "previous"]),
        fs.hostile_values() | st.fixed_dictionaries({"com": st.sampled_from(["linear", "bogus"])}),
    ),
    delay=fs.mostly(st.sampled_from([0.0, 1e-4, -1e-4, 1.0]), fs.scalars()),
    command=fs.mostly(st.just("com"), st.sampled_from(["xj", "fr", "t", "bogus"]) | fs.scalars()),
)
@example(edits=[("xj", 0, 1e308)], hold="steps", delay=0.0, command="com")  # its RMS error overflowed to inf
# a hold's step one rounding step long, then delayed: its two times became one
@example(edits=[("t", 0, 1e-7), ("com", 9, 1e-7)], hold="previous", delay=1e-4, command="com")
@example(edits=[], hold="steps", delay=0.0, command=0.0)  # was a TypeError from joining the names
@example(edits=[], hold="steps", delay=549755813888.0, command="com")  # a delay that merged the times
def test_a_replay_of_a_hostile_record_is_finite_or_one_line(tmp_path_factory, edits, hold, delay, command):
    """A record's rows with glitches, repeats and extremes set in, replayed by the model."""
    columns = {name: values.copy() for name, values in BENCH.items()}
    for name, row, value in edits:
        columns[name][row] = value
    path = tmp_path_factory.mktemp("replay") / "bench.csv"
    write_record(path, list(columns), [c.tolist() for c in columns.values()])
    try:
        m = ehsa.read_measurement(path, drop_nan=True)
    except ehsa.ScenarioError as error:
        one_line(str(error))
        return
    if m.duration > 0.05:  # a valid record of a long run: not the fuzz suite's to run
        return
    try:
        found = ehsa.replay("pcomg2", m, command=command, hold=hold, delay=delay)
    except ehsa.ScenarioError as error:
        assert "table signal" not in one_line(str(error))  # never the tables the replay made
        return
    finite_result(found.result)
    for name, values in found.model.items():
        assert values.shape == m.t.shape and np.all(np.isfinite(values)), name
    for value in [*found.rms.values(), *found.max_error.values()]:
        assert math.isfinite(value), (found.rms, found.max_error)


# ------------------------------------------------------------ (d) the stepper
@pytest.fixture(scope="module")
def stepper():
    """A stepper with a digital loop and a sensor delay: every part of its memory in use."""
    return ehsa.Stepper("pcomg2", {"controller.sample_time": 1e-5, "sensor.delay": 2e-6})


inputs = st.none() | fs.near(1e-4) | fs.scalars()
calls = st.one_of(
    st.tuples(st.just("advance"), st.integers(-2, 50), inputs, inputs | fs.near(1e3), st.booleans()),
    st.tuples(
        st.just("until"), fs.any_float | fs.huge_int | fs.scalars(), st.none(), st.none(), st.booleans()
    ),
    st.tuples(
        st.just("state"),
        st.sampled_from([*LOOP_MEMORY, "sensed", "outputs", "step", "bogus"]),
        fs.hostile_values() | fs.near(1e-3) | st.integers(-3, 3),
        st.booleans(),  # the entry removed instead
        st.none(),
    ),
    st.tuples(st.just("reset"), st.none(), st.none(), st.none(), st.none()),
)


@budget(300)
@given(sequence=st.lists(calls, min_size=1, max_size=6))
@example(sequence=[("until", 1e-3 + 1e-18, None, None, False)])
def test_a_sequence_of_stepper_calls_is_finite_or_one_line_and_a_refusal_changes_nothing(stepper, sequence):
    """Each call advances (by whole steps, or to a drawn time), sets the state with one
    entry changed (or removed), or resets; a refused call leaves the state as it was."""
    stepper.reset()
    for what, a, b, c, d in sequence:
        before = stepper.state
        try:
            if what == "advance":
                out = stepper.advance(stepper.t + a * stepper.dt, com=b, fr=c, traces=d)
            elif what == "until":
                if isinstance(a, (int, float)) and not isinstance(a, bool) and 0.01 < a < 1e10:
                    continue  # a valid call of up to 10¹⁶ steps: not the suite's to make
                out = stepper.advance(a, traces=d)
            elif what == "state":
                state = dict(before)
                if c:
                    state.pop(a, None)
                else:
                    state[a] = b
                stepper.state = state
                continue
            else:
                stepper.reset()
                continue
        except ehsa.ScenarioError as error:
            message = one_line(str(error))
            if not message.startswith("the run diverged"):
                after, rings = stepper.state, ("sensed", "outputs")
                assert {k: v for k, v in after.items() if k not in rings} == {
                    k: v for k, v in before.items() if k not in rings
                }, message
                assert all(np.array_equal(after[ring], before[ring]) for ring in rings), message
            continue
        event("result")
        assert math.isfinite(out.t) and out.t == stepper.t
        assert all(math.isfinite(v) for v in out.values.values()), out.values
        if out.traces is not None:
            assert all(np.all(np.isfinite(v)) for v in out.traces.values())


# ------------------------------------------------------------ (b) files through the command line
def ehsa_cli(*args: str) -> tuple[int, str, str]:
    """``ehsa ARGS`` in this process (the compiled loops are this process's): its exit
    status, stdout and stderr."""
    from ehsa.cli import main

    out, err = io.StringIO(), io.StringIO()
    formatwarning = warnings.formatwarning
    with mock.patch.object(sys, "argv", ["ehsa", *args]), redirect_stdout(out), redirect_stderr(err):
        try:
            main()
            code = 0
        except SystemExit as exit_:
            code = exit_.code
        finally:
            warnings.formatwarning = formatwarning
    return code, out.getvalue(), err.getvalue()


def refused(code: int, err: str) -> str:
    """The one line of a refusal: a non-zero exit, its error the last line on stderr
    (after any warnings), no traceback."""
    event("refused")
    assert code not in (0, None), err
    assert "Traceback" not in err and "internal error" not in err, err
    lines = err.splitlines()
    assert lines and lines[-1].startswith("ehsa: error: "), err
    assert all(line.startswith("warning: ") for line in lines[:-1]), err
    return one_line(lines[-1])


def toml_of(tables: dict) -> str:
    """``tables`` as a TOML file; what tomli_w cannot write (a None, an integer beyond
    64 bits) is left out."""
    cleaned = {}
    for key, value in tables.items():
        if isinstance(value, dict):
            value = {k: v for k, v in value.items() if _tomlable(v)}
        if _tomlable(value):
            cleaned[key] = value
    return tomli_w.dumps(cleaned)


def _tomlable(value) -> bool:
    try:
        tomli_w.dumps({"x": value})
    except (TypeError, ValueError, OverflowError):
        return False
    return True


def nested(overrides: dict) -> dict:
    """Dotted keys as TOML tables (``friction.model`` → ``[friction] model``); a key
    without a table stays at the top."""
    tables: dict = {}
    for key, value in overrides.items():
        table, dot, name = str(key).partition(".")
        if dot and name and isinstance(tables.setdefault(table, {}), dict):
            tables[table][name] = value
        elif not dot:
            tables[key] = value
    return tables


#: The keys a scenario file's run may set: any that compiles no new loop (nor sets the
#: step and the span, which bound its cost).
RUN_KEYS = [key for key in fs.SERVO_KEYS if key not in fs.COMPILING_KEYS]


@budget(150)
@given(overrides=fs.overrides(fs.SERVO_KEYS, max_size=4), raw=st.sampled_from(["", "[solver\n", "x = \n"]))
def test_show_of_a_scenario_file_prints_it_or_is_one_line(tmp_path_factory, overrides, raw):
    path = tmp_path_factory.mktemp("show") / "case.toml"
    path.write_text(toml_of(nested(overrides)) + raw)
    code, out, err = ehsa_cli("show", str(path))
    if code == 0:
        from ehsa.scenario.describe import commented_toml

        event("result")
        assert not raw.strip() and out == commented_toml(ehsa.load_scenario(path)), err
    else:
        refused(code, err)


@budget(30)
@given(overrides=fs.overrides(RUN_KEYS, max_size=3))
def test_run_of_a_scenario_file_writes_every_output_or_none(tmp_path_factory, overrides):
    folder = tmp_path_factory.mktemp("run")
    (folder / "case.toml").write_text(toml_of(nested(overrides)))
    out = folder / "out"
    code, stdout, err = ehsa_cli(
        "run", str(folder / "case.toml"), "--set", "solver.duration=0.001", "--out", str(out)
    )
    written = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if code == 0:
        event("result")
        assert written == ["case.csv", "case.csv.json", "case.png"], (written, err)
        assert "steps" in stdout
        table = np.loadtxt(out / "case.csv", delimiter=",", skiprows=1)
        assert np.all(np.isfinite(table)) and table.shape[0] > 1
        json.loads((out / "case.csv.json").read_text())
    else:
        refused(code, err)
        assert written == [], written  # no half of the outputs


SWEEP_KEYS = ["friction.static_force", "load.amplitude", "servovalve.flow_gain"]
distributions = st.fixed_dictionaries(
    {"distribution": fs.mostly(st.sampled_from(["normal", "uniform", "lognormal"]), fs.scalars())},
    optional={
        "mean": fs.mostly(fs.plausible(2000.0), fs.near(2000.0)),
        "std": fs.mostly(fs.plausible(10.0), fs.near(10.0)),
        "low": fs.mostly(fs.plausible(1500.0), fs.near(1500.0)),
        "high": fs.mostly(fs.plausible(2500.0), fs.near(2500.0)),
        "median": fs.plausible(2000.0),
        "sigma": fs.mostly(fs.plausible(0.1), fs.near(0.1)),
        "bounds": st.lists(fs.mostly(fs.plausible(2000.0), fs.near(2000.0)), max_size=3),
    },
)
axes = fs.mostly(
    st.lists(fs.mostly(fs.plausible(2000.0), fs.near(2000.0)), min_size=1, max_size=3) | distributions,
    fs.hostile_values(),
)
sweep_keys = fs.mostly(st.sampled_from(SWEEP_KEYS), st.sampled_from([*fs.UNKNOWN_KEYS, "solver.dt", "kind"]))


@budget(60)
@given(
    parameters=st.dictionaries(sweep_keys, axes, max_size=2),
    extra=st.fixed_dictionaries(
        {},
        optional={
            "seed": fs.mostly(st.integers(0, 10), fs.huge_int | fs.scalars()),
            # a valid sweep of a million samples is not the suite's to run: no large count
            "samples": fs.mostly(
                st.integers(1, 3),
                st.integers(-(2**70), 0) | fs.any_float | fs.sampled_text(),
            ),
            "metrics": st.lists(st.sampled_from(["final_error", "rest_time", "bogus"]), max_size=2)
            | fs.scalars(),
            "traces": st.fixed_dictionaries(
                {"names": st.lists(st.sampled_from(["xj", "bogus"]), max_size=2)},
                optional={"every": st.integers(-1, 3) | fs.scalars()},
            )
            | fs.scalars(),
        },
    ),
    metric=st.sampled_from(["final_error", "rest_time", "steps", "bogus", ""]),
)
@example(parameters={"friction.static_force": [1800.0, 2200.0]}, extra={"seed": 1}, metric="rest_time")
@example(
    parameters={}, extra={"traces": 0.0}, metric="final_error"
)  # was "a valid dictionary or instance of KeptTraces"
def test_a_sweep_file_writes_its_whole_table_or_is_one_line(tmp_path_factory, parameters, extra, metric):
    """And its report is written, or refused in one line, for any metric named."""
    folder = tmp_path_factory.mktemp("sweep")
    spec = {"scenario": "pcomg2", **extra, "overrides": {"solver.duration": 1e-3}, "parameters": parameters}
    (folder / "sweep.toml").write_text(toml_of(spec))
    out = folder / "out"
    code, stdout, err = ehsa_cli("sweep", str(folder / "sweep.toml"), "--out", str(out))
    if code != 0:
        refused(code, err)
        assert not (out / "runs.parquet").exists()
        return
    import pyarrow.parquet as pq

    event("result")
    runs = pq.read_table(out / "runs.parquet").to_pydict()
    assert len(runs["run"]) == int(stdout.split()[0]) > 0, stdout
    assert set(runs["status"]) <= {"ok", "invalid"}, runs["status"]
    json.loads((out / "sweep.json").read_text())
    for key, values in runs.items():
        if key not in ("run", "seed", "status", "message"):
            assert all(v is None or not isinstance(v, float) or math.isfinite(v) for v in values), key
    code, stdout, err = ehsa_cli("sweep-report", str(out), "--metric", metric)
    if code != 0:
        refused(code, err)
        return
    for path in stdout.rpartition("wrote ")[2].strip().split(", "):
        assert Path(path).is_file() and Path(path).stat().st_size > 0, path


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A folder with a 3 ms record of pcomg2's step (t, com, xj, p12) at 0.1 ms."""
    folder = tmp_path_factory.mktemp("bench")
    result = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 3e-3, "solver.output_dt": 1e-4}))
    names = ["t", "com", "xj", "p12"]
    write_record(folder / "record.csv", names, [result.channels[n].tolist() for n in names])
    return folder


#: The unknowns a fit may take, each with its scenario's value (the middle of its bounds).
FIT_KEYS = {
    "friction.dynamic_force": fs.DEFAULTS["friction.dynamic_force"],
    "servovalve.torque_motor_gain": fs.DEFAULTS["servovalve.torque_motor_gain"],
    "inputs.delay": 1e-4,
    "offsets.xj": 1e-6,
}


@st.composite
def fit_parameter(draw) -> tuple[str, dict]:
    """An unknown and its bounds: about its value, or hostile; or an unknown key."""
    key = draw(
        fs.mostly(st.sampled_from(list(FIT_KEYS)), st.sampled_from([*fs.UNKNOWN_KEYS, "offsets.bogus"]))
    )
    value = FIT_KEYS.get(key, 1.0)
    good = st.fixed_dictionaries(
        {
            "min": st.floats(0.0, 0.9).map(lambda f: f * value),
            "max": st.floats(1.1, 3.0).map(lambda f: f * value),
        }
    )
    bad = st.fixed_dictionaries(
        {"min": fs.near(value), "max": fs.near(value)},
        optional={"start": fs.near(value), "extra": fs.scalars()},
    )
    return key, draw(fs.mostly(good, bad | fs.hostile_values()))


@budget(30)
@given(
    parameters=st.lists(fit_parameter(), min_size=1, max_size=2).map(dict),
    outputs=st.dictionaries(
        fs.mostly(st.sampled_from(["xj", "p12"]), st.sampled_from(["com", "t", "bogus"])),
        fs.mostly(fs.plausible(1e-6), fs.near(1e-6)),
        min_size=1,
        max_size=2,
    ),
    inputs=st.fixed_dictionaries(
        {},
        optional={
            "command": fs.mostly(st.just("com"), st.sampled_from(["xj", "t", "bogus"])),
            "hold": fs.mostly(st.sampled_from(["steps", "previous", "linear"]), fs.scalars()),
        },
    ),
    optimizer=st.fixed_dictionaries(
        {"method": fs.mostly(st.just("local"), st.sampled_from(["global", "bogus"]))},
        optional={  # a budget of millions of runs is valid, and not the suite's to spend
            "max_evaluations": st.integers(-(2**70), 12) | fs.any_float | fs.sampled_text(),
            "horizons": st.integers(0, 3),
        },
    ),
)
@example(
    parameters={"friction.dynamic_force": {"min": 1000.0, "max": 2000.0}},
    outputs={"xj": 1e-6},
    inputs={},
    optimizer={"method": "local", "max_evaluations": 8},
)
@example(  # the alternatives pydantic tried were named as keys: inputs.hold.str, …function-after[…]
    parameters={"friction.dynamic_force": {"min": 1000.0, "max": 2000.0}},
    outputs={"xj": 1e-6},
    inputs={"hold": 1.5},
    optimizer={"method": "local"},
)
def test_a_fit_file_writes_its_whole_folder_or_is_one_line(
    bench, tmp_path_factory, parameters, outputs, inputs, optimizer
):
    from ehsa.health.identification import OUTPUT_FILES

    folder = tmp_path_factory.mktemp("fit")
    optimizer = {"max_evaluations": 8, **optimizer}  # a bounded fit, unless the budget is what is drawn
    spec = {
        "scenario": "pcomg2",
        "measurement": str(bench / "record.csv"),
        "inputs": inputs,
        "outputs": outputs,
        "parameters": parameters,
        "optimizer": optimizer,
    }
    (folder / "fit.toml").write_text(toml_of(spec))
    out = folder / "out"
    code, stdout, err = ehsa_cli("identify", str(folder / "fit.toml"), "--out", str(out))
    if code != 0:
        refused(code, err)
        assert not [name for name in OUTPUT_FILES if (out / name).exists()]
        return
    event("result")
    fit = json.loads(
        (out / "fit.json").read_text(), parse_constant=lambda word: pytest.fail(f"{word} in fit.json")
    )
    assert set(fit["parameters"]) == set(parameters)
    for path in stdout.rpartition("wrote ")[2].strip().split(", "):
        assert Path(path).is_file(), path
    identified = ehsa.load_scenario(out / "identified.toml")  # the model with its estimates
    for key, estimate in fit["parameters"].items():
        table, _, name = key.partition(".")
        if hasattr(identified, table) and hasattr(getattr(identified, table), name):
            assert getattr(getattr(identified, table), name) == pytest.approx(estimate["value"]), key


@pytest.mark.parametrize("table, name", [("outputs", "t"), ("inputs", "t")])
def test_the_time_refused_as_a_fits_channel_is_not_listed_as_allowed(tmp_path, table, name):
    """Found by the fuzz suite: ``outputs.t: not a channel (allowed: t, com, …)``."""
    from ehsa.health.fitfile import load_fit

    outputs, inputs = ({name: 1e-6}, {}) if table == "outputs" else ({"xj": 1e-6}, {"command": name})
    spec = {"scenario": "pcomg2", "inputs": inputs, "outputs": outputs}
    (tmp_path / "fit.toml").write_text(
        toml_of({**spec, "parameters": {"friction.dynamic_force": {"min": 1.0, "max": 2.0}}})
    )
    with pytest.raises(ehsa.ScenarioError, match="not a channel") as caught:
        load_fit(tmp_path / "fit.toml")
    allowed = str(caught.value).partition("(allowed: ")[2].partition(")")[0].split(", ")
    assert "xj" in allowed and name not in allowed


# ------------------------------------------------------------ (e) the explorer's API
@pytest.fixture(scope="module")
def explorer(tmp_path_factory):
    """``(host, port)`` of an explorer served in this process (its runs use this
    process's compiled loops) over a folder of good and damaged results; it stops by
    itself a minute after its last answer."""
    import queue
    from urllib.parse import urlsplit

    from ehsa.serve import Explorer, serve

    root = tmp_path_factory.mktemp("served")
    (root / "cases").mkdir()
    (root / "cases" / "profile.csv").write_text("t,com\n0,0\n0.0005,1e-4\n0.001,1e-4\n")
    (root / "cases" / "profile.toml").write_text(
        '[command]\nkind = "table"\nfile = "profile.csv"\n[solver]\nduration = 0.001\n'
    )
    sweep = (
        'scenario = "pcomg2"\ntraces = {names = ["xj"], every = 10}\n[overrides]\n"solver.duration" = 0.001\n'
    )
    (root / "sweep.toml").write_text(sweep + '[parameters]\n"friction.static_force" = [1900.0, 2100.0]\n')
    ehsa.run_sweep(ehsa.load_sweep(root / "sweep.toml"), root / "swept")
    for folder, name, content in [
        ("damaged", "runs.parquet", b"PAR1 not really"),
        ("nan-fit", "fit.json", b'{"converged": true, "value": NaN}'),
        ("odd", "diagnosis.json", b"[1, 2"),
        ("figure", "fit.png", b"\x89PNG not really"),
    ]:
        (root / folder).mkdir()
        (root / folder / name).write_bytes(content)
    (root / "loop").symlink_to("loop")
    ready: queue.Queue = queue.Queue()
    threading.Thread(
        target=serve,
        args=(Explorer(root),),
        kwargs={"port": 0, "stop_after": 60.0, "ready": ready.put},
        daemon=True,
    ).start()
    url = urlsplit(ready.get(timeout=60))
    return url.hostname, url.port


def ask(explorer, method: str, target: str, body: bytes | None = None, kind: str = "application/json"):
    """``(status, content type, bytes)`` of one request; a hang fails on the socket's timeout."""
    connection = http.client.HTTPConnection(*explorer, timeout=60)
    try:
        headers = {"Content-Type": kind} if body is not None else {}
        connection.request(method, target, body=body, headers=headers)
        answer = connection.getresponse()
        return answer.status, answer.getheader("Content-Type", ""), answer.read()
    finally:
        connection.close()


def check_answer(status: int, kind: str, content: bytes) -> None:
    """A 2xx or 4xx answer; an error is JSON of one line; JSON holds no NaN or ∞."""
    assert 200 <= status < 300 or 400 <= status < 500, (status, content[:300])
    if status >= 400:
        assert kind.startswith("application/json"), (status, kind)
        one_line(json.loads(content)["error"])
    else:
        event("result")
        if kind.startswith("application/json"):
            json.loads(content, parse_constant=lambda word: pytest.fail(f"{word} in an answer"))


PATHS = ["swept", "damaged", "nan-fit", "odd", "figure", "figure/fit.png", "loop", "cases", "/etc/passwd"]
PATHS += ["../..", "", ".", "swept/../../x", "%00", "swept\0", "é" * 3, "a" * 300]
path_values = st.sampled_from(PATHS) | st.text(max_size=8)
queries = st.dictionaries(
    st.sampled_from(["path", "run", "x", ""]),
    path_values | st.sampled_from(["0", "1", "-1", "9" * 30]),
    max_size=2,
)
ROUTES = ["/", "/index.html", "/static/app.js", "/static/../serve.py", "/static/x.css", "/api/start"]
ROUTES += ["/api/scenario", "/api/shape", "/api/run", "/api/download/toml", "/api/download/csv", "/api/sweep"]
ROUTES += [
    "/api/sweep/traces",
    "/api/fit",
    "/api/diagnosis",
    "/api/image",
    "/api",
    "/api/run/",
    "//api/start",
]
routes = st.sampled_from(ROUTES)
override_texts = st.dictionaries(
    st.sampled_from([*fs.NUMERIC_KEYS[:20], "command.kind", "command.file", "solver.duration", "bogus", ""]),
    st.sampled_from(
        ["0.001", "1e-4", "nan", "inf", "-1", "1e308", "'table'", "'step'", "[1, 2]", "{a = 1}", "", "["]
    )
    | path_values
    | fs.scalars()
    | fs.hostile_values(),
    max_size=3,
)
sources = st.one_of(
    st.fixed_dictionaries(
        {"preset": st.sampled_from(["pcomg2", "bogus", "coulomb-oscillator"]) | fs.scalars()}
    ),
    st.fixed_dictionaries(
        {"file": st.sampled_from(["cases/profile.toml", "sweep.toml", "loop", "cases"]) | path_values}
    ),
    st.fixed_dictionaries(
        {
            "toml": st.sampled_from(
                ["", "[solver\n", "x = 1\n", '[command]\nkind = "table"\nfile = "/etc/passwd"\n']
            )
        }
    ),
    fs.hostile_values(),
)
bodies = st.fixed_dictionaries(
    {},
    optional={
        "source": sources,
        "overrides": override_texts | fs.hostile_values(),
        "models": st.lists(st.sampled_from(["stick-slip", "bogus", ""]) | fs.scalars(), max_size=8)
        | fs.scalars(),
        "table": st.sampled_from(["command", "load", "force", "friction"]) | fs.scalars(),
        "kind": st.sampled_from(["step", "sine", "table", "bogus"]) | fs.scalars(),
    },
)


@budget(500)
@given(
    method=st.sampled_from(["GET", "POST"]),
    route=routes,
    query=queries,
    body=bodies,
)
@example(
    method="POST",
    route="/api/run",
    query={},
    body={"source": {"preset": "pcomg2"}, "overrides": {"solver.duration": "0.001"}},
)
def test_the_explorer_answers_every_request_with_json_or_one_line(explorer, method, route, query, body):
    from urllib.parse import urlencode

    given = body.get("overrides")
    if method == "POST" and isinstance(given, dict) and "solver.duration" not in given:
        body = {**body, "overrides": {**given, "solver.duration": "0.001"}}  # a short run
    target = route + ("?" + urlencode(query) if query else "")
    payload = json.dumps(body).encode() if method == "POST" else None
    check_answer(*ask(explorer, method, target, payload))


@budget(100)
@given(
    payload=st.binary(max_size=64)
    | st.sampled_from([b"[]", b"1", b'{"source": NaN}', b"[" * 5000, b"\xff\xfe"]),
    kind=st.sampled_from(["application/json", "text/plain", "", "application/json; charset=latin-1"]),
)
def test_a_garbage_body_is_refused_in_one_line(explorer, payload, kind):
    status, answer_kind, content = ask(explorer, "POST", "/api/run", payload, kind)
    assert 400 <= status < 500, (status, content[:200])
    check_answer(status, answer_kind, content)


@budget(20)
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(["t", "com", "xj"]), st.integers(0, 30), fs.near(1e-4)), max_size=2
    ),
    options=st.lists(
        st.sampled_from(["--hold=previous", "--hold=bogus", "--delay=1e-4", "--delay=nan", "--drop-nan"]),
        max_size=2,
    ),
)
@example(edits=[], options=[])  # the model's jack does not rest: its rest time was written as nan
def test_replay_of_a_record_writes_every_output_or_none(tmp_path_factory, edits, options):
    folder = tmp_path_factory.mktemp("replay-cli")
    columns = {name: values.copy() for name, values in BENCH.items()}
    for name, row, value in edits:
        columns[name][row] = value
    write_record(folder / "bench.csv", list(columns), [c.tolist() for c in columns.values()])
    out = folder / "out"
    code, stdout, err = ehsa_cli("replay", "pcomg2", str(folder / "bench.csv"), *options, "--out", str(out))
    written = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if code != 0:
        refused(code, err)
        assert not written, written
        return
    event("result")
    assert written == sorted(
        [
            "errors.csv",
            "errors.csv.json",
            "model.csv",
            "model.csv.json",
            "replay.png",
            "segments.csv",
            "segments.csv.json",
        ]
    ), written
    for name in ("errors.csv", "segments.csv", "model.csv"):
        text = (out / name).read_text().lower()
        assert "nan" not in text and "inf" not in text, (name, text[:400])


@budget(250)
@given(
    table=fs.mostly(fs.two_columns(), fs.record_tables()),
    preamble=st.sampled_from(["", "# a bench profile\n", "\n\n", "time;value\n", "t,com,extra\n", "\ufeff"]),
)
@example(table=(["t", "com"], [[0.0, 1e-4], [0.0, 1e-4]]), preamble="")
# a way to the final command so short (subnormal) that its reciprocal overflowed: overshoot = inf
@example(table=(["t", "com"], [[0.0, 1e-4], [-0.00096, -2.225073858507203e-309]]), preamble="")
def test_a_table_signal_file_loads_and_runs_or_is_one_line(tmp_path_factory, table, preamble):
    """A tabulated command read from a CSV file of hostile rows."""
    names, columns = table
    path = tmp_path_factory.mktemp("table") / "profile.csv"
    write_record(path, names, columns)
    path.write_text(preamble + path.read_text())
    try:
        scenario = ehsa.load_scenario("pcomg2", {**QUICK, "command.kind": "table", "command.file": str(path)})
        result = ehsa.simulate(scenario)
    except ehsa.ScenarioError as error:
        assert "command" in one_line(str(error)), str(error)
        return
    finite_result(result)


@budget(200)
@given(
    key=st.sampled_from([*fs.SERVO_KEYS[:30], *fs.UNKNOWN_KEYS]) | st.text(max_size=8),
    text=st.sampled_from(["1e-4", "'table'", "[1, 2]", "{a = 1}", "nan", "true", "'", "[", "1e999"])
    | st.text(max_size=12)
    | st.floats(1e-6, 1e4).map(str),
    equals=st.sampled_from(["=", "==", " = ", ""]),
)
@example(key="friction.static_force", text="1" * 5000, equals="=")
def test_a_set_option_is_shown_or_is_one_line(key, text, equals):
    code, out, err = ehsa_cli("show", "pcomg2", "--set", f"{key}{equals}{text}")
    if code == 0:
        event("result")
        assert "[solver]" in out, out[:200]
    else:
        refused(code, err)
