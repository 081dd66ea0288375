"""The contract of every entry point, fuzzed (Hypothesis): a result, or one line naming
what is at fault with a non-zero exit; never a traceback, a hang, a non-finite number
reported as a result, or a half-written folder (issue 21).

Hypothesis draws the inputs (``tests/fuzz_strategies.py``): scenario overrides, scenario,
sweep and fit files through the command line, records in every format the reader takes,
stepper calls, the explorer's HTTP API. Each property is bounded (a few dozen examples of
runs of a millisecond, on loops the suite compiles anyway) and derandomized, so that the
suite stays reproducible and short; ``--hypothesis-profile=fuzz-long`` draws many more
(CONTRIBUTING.md).
"""

import http.client
import io
import json
import math
import sys
import threading
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import ehsa
from tests import fuzz_strategies as fs

settings.register_profile(
    "fuzz",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("fuzz-long", parent=settings.get_profile("fuzz"), max_examples=2000)
#: The profile the suite runs with, unless ``--hypothesis-profile`` names another.
SHORT = settings.get_profile("fuzz")

QUICK = {"solver.duration": 1e-3}
#: The most steps a fuzzed run may make: a drawn step may ask for billions, which is a
#: valid scenario, not a test's to run.
MAX_STEPS = 20_000


def one_line(message: str) -> str:
    """``message``, checked to be one line of a refusal, not a traceback."""
    assert message.strip(), "an empty message"
    assert "\n" not in message.strip(), message
    assert "Traceback" not in message, message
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
    for name, trace in result.channels.items():
        assert np.all(np.isfinite(trace)), name
    for name, value in result.metrics.items():
        assert value is None or math.isfinite(value), (name, value)


# ------------------------------------------------------------ (a) overrides
@settings(SHORT, max_examples=150)
@given(
    preset=st.sampled_from(["pcomg2", "pcarg2-ls", "coulomb-oscillator"]),
    overrides=fs.overrides(fs.SERVO_KEYS + fs.MECHANISM_KEYS, max_size=4),
)
@example(preset="pcomg2", overrides={"friction.static_force": math.nan})
@example(preset="pcomg2", overrides={"friction": {"model": {"deeper": [1]}}})
def test_an_override_loads_a_scenario_or_is_one_line_naming_its_key(preset, overrides):
    try:
        scenario = ehsa.load_scenario(preset, overrides)
    except ehsa.ScenarioError as error:
        message = one_line(str(error))
        assert names_a_key(message, overrides), (message, overrides)
        return
    values = [v for table in scenario.to_dict().values() if isinstance(table, dict) for v in table.values()]
    numbers = [v for v in values if isinstance(v, float)]
    assert all(math.isfinite(v) for v in numbers), scenario.to_dict()
    assert ehsa.load_scenario(preset, overrides).to_toml() == scenario.to_toml()


@settings(SHORT, max_examples=60)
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
def write_record(path: Path, names: list[str], columns: list[list]) -> None:
    """The columns as a file of ``path``'s format: CSV text as a hand or a logger writes
    it, Parquet through pyarrow (text columns as text), MAT through scipy (numbers only)."""
    if path.suffix == ".csv":
        lines = [",".join(names)] + [",".join(str(c) for c in row) for row in zip(*columns)]
        path.write_text("\n".join(lines) + "\n")
    elif path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = [pa.array([str(c) for c in column]) if any(isinstance(c, str) for c in column)
                  else pa.array(column, pa.float64()) for column in columns]
        pq.write_table(pa.Table.from_arrays(arrays, names=names), path)
    else:
        import scipy.io

        content = {}
        for name, column in zip(names, columns):
            if name.isidentifier():  # a MAT variable is an identifier, and named once
                content[name] = np.array([c if isinstance(c, float) else np.nan for c in column])
        scipy.io.savemat(path, content)


def check_measurement(m) -> None:
    """A measurement holds finite, strictly increasing times and a finite value of
    each channel at each."""
    assert m.t.size >= 2 and np.all(np.isfinite(m.t)) and np.all(np.diff(m.t) > 0)
    for name, values in m.channels.items():
        assert values.shape == m.t.shape and np.all(np.isfinite(values)), name


@settings(SHORT, max_examples=120)
@given(
    table=fs.record_tables(),
    suffix=st.sampled_from([".csv", ".csv", ".parquet", ".mat"]),
    columns=st.none() | st.dictionaries(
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
    path = tmp_path_factory.mktemp("record") / f"record{suffix}"
    write_record(path, names, values)
    try:
        m = ehsa.read_measurement(path, columns, drop_nan=drop_nan)
    except ehsa.ScenarioError as error:
        message = one_line(str(error))
        assert str(path) in message or message.startswith("columns"), message
        return
    check_measurement(m)


@settings(SHORT, max_examples=25)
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


@settings(SHORT, max_examples=40)
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(["t", "com", "xj"]), st.integers(0, 30), fs.near(1e-4)), max_size=3
    ),
    hold=st.sampled_from(["steps", "linear", "previous", "bogus"]),
    delay=st.sampled_from([0.0, 1e-4, -1e-4, math.nan, 1.0]),
)
@example(edits=[("xj", 0, 1e308)], hold="steps", delay=0.0)  # its RMS error overflowed to inf
def test_a_replay_of_a_hostile_record_is_finite_or_one_line(tmp_path_factory, edits, hold, delay):
    """A record's rows with glitches, repeats and extremes set in, replayed by the model."""
    columns = {name: values.copy() for name, values in BENCH.items()}
    for name, row, value in edits:
        columns[name][row] = value
    path = tmp_path_factory.mktemp("replay") / "bench.csv"
    write_record(path, list(columns), [c.tolist() for c in columns.values()])
    try:
        m = ehsa.read_measurement(path, drop_nan=True)
        if m.duration > 0.05:  # a valid record of a long run: not the fuzz suite's to run
            return
        found = ehsa.replay("pcomg2", m, hold=hold, delay=delay)
    except ehsa.ScenarioError as error:
        one_line(str(error))
        return
    finite_result(found.result)
    for name, values in found.model.items():
        assert values.shape == m.t.shape and np.all(np.isfinite(values)), name
    for value in [*found.rms.values(), *found.max_error.values()]:
        assert math.isfinite(value), (found.rms, found.max_error)
