"""Command, load and force signals: grid sampling, values at any time, breakpoints."""

import math

import numpy as np
import pytest

import ehsa
from ehsa.signals import RampSignal, SineSignal, StepSignal


def test_step_switches_at_the_rounded_grid_index():
    s = StepSignal(kind="step", initial=1.0, amplitude=3.0, time=0.00105)
    values = s.sample(2000, 1e-6)
    assert np.flatnonzero(values == 3.0)[0] == 1050
    assert s.value(0.00104) == 1.0 and s.value(0.00105) == 3.0
    assert s.breakpoints(1.0) == [0.00105]


def test_ramp():
    r = RampSignal(kind="ramp", initial=2.0, amplitude=12.0, time=1.0, duration=2.0)
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0])
    assert r.sample(4, 1.0).tolist() == [2.0, 2.0, 7.0, 12.0, 12.0]
    assert [r.value(x) for x in t] == [2.0, 2.0, 4.5, 7.0, 12.0, 12.0]
    assert r.breakpoints(5.0) == [1.0, 3.0]


def test_sine():
    s = SineSignal(kind="sine", offset=1.0, amplitude=2.0, frequency=5.0, phase=0.5, time=0.1)
    assert s.value(0.05) == 1.0
    assert s.value(0.1 + 0.03) == pytest.approx(1.0 + 2.0 * math.sin(2 * math.pi * 5 * 0.03 + 0.5))
    grid = s.sample(1000, 1e-3)
    assert grid[500] == pytest.approx(s.value(0.5))


def test_a_signal_kind_change_replaces_the_table(tmp_path):
    path = tmp_path / "sine.toml"
    path.write_text(
        '[command]\nkind = "sine"\noffset = 0.0\namplitude = 1e-4\n'
        "frequency = 10.0\nphase = 0.0\ntime = 0.0\n"
    )
    s = ehsa.load_scenario(path)
    assert s.command.kind == "sine" and s.command.frequency == 10.0
    r = ehsa.simulate(s.updated({"solver.duration": 0.01}))
    assert r.com[25] == pytest.approx(1e-4 * math.sin(2 * math.pi * 10 * 25e-5))


def test_signal_errors_name_the_key():
    with pytest.raises(
        ehsa.ScenarioError, match=r"command\.frequency = -1\.0: Input should be greater than 0"
    ):
        ehsa.load_scenario(
            "pcomg2",
            {
                "command.kind": "sine",
                "command.offset": 0.0,
                "command.amplitude": 1e-4,
                "command.frequency": -1.0,
                "command.phase": 0.0,
                "command.time": 0.0,
            },
        )
    with pytest.raises(ehsa.ScenarioError, match=r"load\.duration = 0\.0: Input should be greater than 0"):
        ehsa.load_scenario(
            "pcarg2",
            {
                "load.kind": "ramp",
                "load.initial": 0.0,
                "load.amplitude": 1.0,
                "load.time": 0.0,
                "load.duration": 0.0,
            },
        )
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"load\.rate: unknown key \(allowed: kind, initial, amplitude, time, duration\)",
    ):
        ehsa.load_scenario("pcarg2", {"load.kind": "ramp", "load.rate": 3.0})


def test_chirp_sweeps_its_frequency():
    from ehsa.signals import ChirpSignal

    c = ChirpSignal(
        kind="chirp",
        offset=0.0,
        amplitude=1.0,
        start_frequency=1.0,
        end_frequency=21.0,
        duration=2.0,
        time=0.5,
    )
    assert c.value(0.4) == 0.0 and c.value(2.6) == 0.0
    # instantaneous frequency f0 + (f1 − f0)·τ/T: the phase at τ is 2π(τ + 5τ²)
    assert c.value(0.5 + 0.3) == pytest.approx(math.sin(2 * math.pi * (0.3 + 5 * 0.09)))


def test_square_wave_levels_and_edges():
    from ehsa.signals import SquareSignal

    q = SquareSignal(kind="square", offset=1.0, amplitude=2.0, frequency=10.0, duty=0.25, time=0.1)
    assert q.value(0.05) == 1.0
    assert q.value(0.11) == 3.0 and q.value(0.13) == -1.0 and q.value(0.21) == 3.0
    assert q.breakpoints(0.3)[:4] == pytest.approx([0.1, 0.125, 0.2, 0.225])


def test_tabulated_step_reproduces_the_step_preset_exactly(run):
    step = run("pcomg2", {"solver.output_dt": 1e-6})
    table = run(
        "pcomg2",
        {
            "solver.output_dt": 1e-6,
            "command.kind": "table",
            "command.times": [0.0, 1.0],
            "command.values": [2e-4, 2e-4],
        },
    )
    assert np.array_equal(step.xj, table.xj) and np.array_equal(step.ff, table.ff)
    assert step.metrics == table.metrics


@pytest.mark.parametrize("method, dt", [("fixed-step", 1e-6), ("fixed-step", 1e-7), ("trapezoidal", 1e-6)])
def test_a_table_jump_at_a_time_off_the_floats_of_the_grid_switches_as_a_step(method, dt):
    """450000·1e-6 = 0.44999999999999996 < 0.45: a table that jumps at 0.45 s (its point
    just before, then the new value) switches at that grid index, as the step signal
    does, not a step later; with either method."""
    jump = 0.45
    base = {"solver.method": method, "solver.duration": 0.5, "solver.dt": dt, "solver.output_dt": 1e-4}
    table = {"load.kind": "table", "load.times": [0.0, float(np.nextafter(jump, -np.inf)), jump, 0.5],
             "load.values": [0.0, 0.0, 5000.0, 5000.0]}  # fmt: skip
    step = {"load.kind": "step", "load.initial": 0.0, "load.amplitude": 5000.0, "load.time": jump}
    tabled = ehsa.simulate(ehsa.load_scenario("pcarg2", {**base, **table}))
    stepped = ehsa.simulate(ehsa.load_scenario("pcarg2", {**base, **step}))
    assert np.array_equal(tabled.xj, stepped.xj) and np.array_equal(tabled.fr, stepped.fr)


def test_tabulated_load_from_a_csv_file_interpolates(tmp_path):
    (tmp_path / "load.csv").write_text("# time [s], load [N]\n0.0, 0.0\n0.01, 8000.0\n0.06, 8000.0\n")
    scenario_file = tmp_path / "case.toml"
    scenario_file.write_text('[load]\nkind = "table"\nfile = "load.csv"\n')
    s = ehsa.load_scenario(scenario_file)
    assert s.load.file == str(tmp_path / "load.csv")  # taken from the scenario's folder
    assert s.load.value(0.005) == pytest.approx(4000.0)
    ramp = ehsa.load_scenario(
        "pcarg2",
        {
            "load.kind": "ramp",
            "load.initial": 0.0,
            "load.amplitude": 8000.0,
            "load.time": 0.0,
            "load.duration": 0.01,
        },
    )
    a, b = ehsa.simulate(s), ehsa.simulate(ramp)
    assert np.allclose(a.xj, b.xj, rtol=0, atol=1e-12 * np.max(np.abs(b.xj)))


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"command.kind": "table"}, r"command: a table signal needs either times and values, or file"),
        (
            {"command.kind": "table", "command.times": [0.0, 0.0], "command.values": [1.0, 2.0]},
            r"command: table signal: times must increase strictly",
        ),
        (
            {"command.kind": "table", "command.times": [0.0], "command.values": [1.0]},
            r"command: table signal: times and values must have the same length ≥ 2 \(got 1 and 1\)",
        ),
        (
            {"command.kind": "table", "command.file": "/nonexistent/load.csv"},
            r"command: table signal file '/nonexistent/load\.csv'",
        ),
        (
            {
                "command.kind": "square",
                "command.offset": 0.0,
                "command.amplitude": 1.0,
                "command.frequency": 1.0,
                "command.duty": 1.5,
                "command.time": 0.0,
            },
            r"command\.duty = 1\.5: Input should be less than 1",
        ),
    ],
)
def test_tabulated_and_periodic_signal_errors(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", overrides)


def test_event_reference_follows_a_square_command(run):
    square = {
        "command.kind": "square",
        "command.offset": 0.0,
        "command.amplitude": 1e-4,
        "command.frequency": 50.0,
        "command.duty": 0.5,
        "command.time": 0.0,
    }
    exact = run("pcomg2", {**square, "solver.method": "event"})
    errors = [
        np.max(np.abs(run("pcomg2", {**square, "solver.dt": dt}).xj - exact.xj)) for dt in (1e-6, 2.5e-7)
    ]
    assert errors[1] < errors[0] / 3


SHAPES = {
    "step": {"kind": "step", "initial": 0.0, "amplitude": 1e-4, "time": 0.001},
    "ramp": {"kind": "ramp", "initial": 0.0, "amplitude": 1e-4, "time": 0.0, "duration": 0.002},
    "sine": {"kind": "sine", "offset": 0.0, "amplitude": 1e-4, "frequency": 50.0, "phase": 0.0, "time": 0.0},
    "chirp": {
        "kind": "chirp",
        "offset": 0.0,
        "amplitude": 1e-4,
        "start_frequency": 10.0,
        "end_frequency": 100.0,
        "duration": 0.004,
        "time": 0.0,
    },
    "square": {
        "kind": "square",
        "offset": 0.0,
        "amplitude": 1e-4,
        "frequency": 200.0,
        "duty": 0.5,
        "time": 0.0,
    },
    "table": {"kind": "table", "times": [0.0, 0.002, 0.005], "values": [0.0, 1e-4, 5e-5]},
    "table file": {"kind": "table", "file": "com.csv"},
}


@pytest.mark.parametrize("shape", list(SHAPES))
@pytest.mark.parametrize("table", ["command", "load"])
def test_every_signal_kind_goes_through_every_output(tmp_path, shape, table):
    """The scenario file, its resolved TOML (``show``), ``run`` (CSV, sidecar, PNG),
    ``Result.to_csv`` and ``plot`` in every format, for each signal shape."""
    import json
    import subprocess
    import sys
    import tomllib

    import tomli_w

    (tmp_path / "com.csv").write_text("time,value\n0.0,0.0\n0.003,1e-4\n")  # a header row
    signal = dict(SHAPES[shape])
    if table == "load":
        signal = {
            k: (v * 8e7 if isinstance(v, float) and k in ("initial", "amplitude", "offset") else v)
            for k, v in signal.items()
        }
        if shape == "table":
            signal["values"] = [v * 8e7 for v in signal["values"]]
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps({"solver": {"duration": 0.005}, table: signal}))
    scenario = ehsa.load_scenario(path)
    assert tomllib.loads(scenario.to_toml()) == scenario.to_dict()
    again = tmp_path / "again.toml"
    again.write_text(scenario.to_toml())
    assert ehsa.load_scenario(again).to_dict() == scenario.to_dict()  # loads back to itself
    result = ehsa.simulate(scenario)
    result.to_csv(tmp_path / "r.csv")
    assert json.loads((tmp_path / "r.csv.json").read_text())["scenario"] == scenario.to_dict()
    for suffix, magic in ((".png", b"\x89PNG"), (".pdf", b"%PDF"), (".svg", b"<?xml")):
        result.plot(tmp_path / f"r{suffix}")
        assert (tmp_path / f"r{suffix}").read_bytes()[: len(magic)] == magic
    if table == "load":
        return  # the command line takes both tables alike
    shown = subprocess.run([sys.executable, "-m", "ehsa", "show", str(path)], capture_output=True, text=True)
    assert shown.returncode == 0 and tomllib.loads(shown.stdout) == scenario.to_dict()
    ran = subprocess.run(
        [sys.executable, "-m", "ehsa", "run", str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert ran.returncode == 0, ran.stderr
    assert (tmp_path / "out" / "case.csv").exists() and (tmp_path / "out" / "case.png").exists()


def test_a_table_file_with_a_header_row_is_read(tmp_path):
    (tmp_path / "load.csv").write_text("# from the bench\ntime [s],load [N]\n0.0,0.0\n0.01,8000.0\n")
    (tmp_path / "case.toml").write_text('[load]\nkind = "table"\nfile = "load.csv"\n')
    assert ehsa.load_scenario(tmp_path / "case.toml").load.value(0.005) == pytest.approx(4000.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("0.0,0.0\n0.01,x\n", r"could not convert string 'x' to float64 at row 1, column 2"),
        (
            "0.0,0.0,1.0\n0.01,1.0,2.0\n",
            r"needs two comma-separated columns \(time, value\) and at least two rows; it has 3 columns",
        ),
        ("0.0,0.0\n0.01,nan\n", r"row 1 is not finite"),
    ],
)
def test_a_table_file_that_is_not_numbers_is_one_line(tmp_path, text, message):
    (tmp_path / "load.csv").write_text(text)
    (tmp_path / "case.toml").write_text('[load]\nkind = "table"\nfile = "load.csv"\n')
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario(tmp_path / "case.toml")


def test_runs_group_by_the_tables_content_not_by_its_file(tmp_path):
    """Two scenarios loaded from one file before and after it changed run with their own
    data in one batch."""
    (tmp_path / "load.csv").write_text("0.0,0.0\n0.001,4000.0\n")
    (tmp_path / "case.toml").write_text(
        '[load]\nkind = "table"\nfile = "load.csv"\n[solver]\nduration = 0.005\n'
    )
    before = ehsa.load_scenario(tmp_path / "case.toml")
    (tmp_path / "load.csv").write_text("0.0,0.0\n0.001,8000.0\n")
    after = ehsa.load_scenario(tmp_path / "case.toml")
    batch = ehsa.simulate_many([before, after], traces=["xj"])
    for scenario, result in zip((before, after), batch):
        assert np.array_equal(result.xj, ehsa.simulate(scenario).xj)
    assert not np.array_equal(batch[0].xj, batch[1].xj)


EVALUATED_SHAPES = [
    {"kind": "step", "initial": 1.0, "amplitude": 3.0, "time": 0.0013},
    {"kind": "ramp", "initial": 1.0, "amplitude": 3.0, "time": 0.001, "duration": 0.002},
    {"kind": "sine", "offset": 0.1, "amplitude": 2.0, "frequency": 50.0, "phase": 0.3, "time": 0.0005},
    {"kind": "chirp", "offset": 0.1, "amplitude": 2.0, "start_frequency": 5.0, "end_frequency": 300.0,
     "duration": 0.003, "time": 0.0005},
    {"kind": "square", "offset": 0.1, "amplitude": 2.0, "frequency": 700.0, "duty": 0.3, "time": 0.0002},
    {"kind": "table", "times": [0.0003, 0.001, 0.0021, 0.003], "values": [1.0, 5.0, -2.0, 4.0]},
]  # fmt: skip


@pytest.mark.parametrize("shape", EVALUATED_SHAPES, ids=[s["kind"] for s in EVALUATED_SHAPES])
@pytest.mark.parametrize(
    "steps, dt, method",
    [(10000, 1e-6, "fixed-step"), (10000, 1e-6, "trapezoidal"), (37, 1.1e-4, "trapezoidal")],
)
def test_the_loops_evaluate_each_signal_as_its_sampling_does(shape, steps, dt, method):
    """The compiled loops evaluate the signals a chunk of steps at a time (no array of
    every step, 10⁴ steps: more than one chunk);
    their values are the sampled ones, bit for bit, as the command trace shows."""
    from pydantic import TypeAdapter

    from ehsa.signals import Signal

    signal = TypeAdapter(Signal).validate_python(shape)
    overrides = {f"command.{key}": value for key, value in shape.items()}
    scenario = ehsa.load_scenario(
        "pcomg2",
        {
            **overrides,
            "solver.dt": dt,
            "solver.duration": steps * dt,
            "solver.output_dt": dt,
            "solver.method": method,
        },
    )
    result = ehsa.simulate(scenario)
    assert np.array_equal(result.com, signal.sample(scenario.solver.steps, dt))
