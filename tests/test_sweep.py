"""Sweeps: their file's contract, reproducible runs, invalid runs as rows, resume."""

import numpy as np
import pyarrow.parquet as pq
import pytest

import ehsa
from ehsa.jobs import CHUNKS_PER_WORKER, DEFAULT_CHUNK, _chunks, finished_runs
from ehsa.sweep import load_sweep, run_sweep

STUDY = """
scenario = "pcomg2"
seed = 7
samples = 3
metrics = ["final_error", "rest_time", "velocity_reversals"]

[overrides]
"solver.duration" = 0.025

[parameters]
"friction.static_force" = [1800.0, 2200.0]
"servovalve.flow_gain" = {distribution = "normal", mean = 0.2, std = 0.01, bounds = [0.19, 0.21]}
"load.amplitude" = {distribution = "lognormal", median = 1000.0, sigma = 0.2}
"solver.dt" = [1e-6, 4e-6]
"""


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    return load_sweep(path)


def rows(path):
    return pq.read_table(path).to_pylist()


def test_runs_cross_the_grid_with_the_samples(study):
    assert study.runs == 2 * 2 * 3
    first, last = study.parameters_of(0), study.parameters_of(11)
    assert (first["friction.static_force"], first["solver.dt"]) == (1800.0, 1e-6)
    assert (last["friction.static_force"], last["solver.dt"]) == (2200.0, 4e-6)


def test_a_run_depends_only_on_seed_and_run_id(study):
    again = load_sweep(study.folder / "study.toml")
    assert [study.parameters_of(r) for r in range(12)] == [again.parameters_of(r) for r in range(12)]
    assert study.parameters_of(3) != study.parameters_of(4)


def test_truncated_and_lognormal_draws(tmp_path):
    path = tmp_path / "draws.toml"
    path.write_text(
        'scenario = "pcomg2"\nseed = 1\nsamples = 4000\n[parameters]\n'
        '"servovalve.flow_gain" = {distribution = "normal", mean = 0.2, std = 0.01, bounds = [0.19, 0.205]}\n'
        '"load.amplitude" = {distribution = "lognormal", median = 1000.0, sigma = 0.2}\n'
        '"friction.dynamic_force" = {distribution = "uniform", low = 1000.0, high = 1400.0}\n'
    )
    sweep = load_sweep(path)
    draws = [sweep.parameters_of(r) for r in range(sweep.runs)]
    gains = np.array([d["servovalve.flow_gain"] for d in draws])
    assert gains.min() >= 0.19 and gains.max() <= 0.205
    assert np.median([d["load.amplitude"] for d in draws]) == pytest.approx(1000.0, rel=0.02)
    logs = np.log([d["load.amplitude"] for d in draws])
    assert np.std(logs) == pytest.approx(0.2, rel=0.05)
    uniform = np.array([d["friction.dynamic_force"] for d in draws])
    assert uniform.min() >= 1000 and uniform.max() <= 1400
    assert np.mean(uniform) == pytest.approx(1200, rel=0.01)


def test_rows_equal_individual_runs(study, tmp_path):
    table = rows(run_sweep(study, tmp_path / "out", workers=1))
    assert [r["run"] for r in table] == list(range(12))
    for row in table:
        parameters = study.parameters_of(row["run"])
        overrides = {"solver.duration": 0.025, **parameters}
        if row["solver.dt"] == 4e-6:  # above the stability limit: a row, not an abort
            assert row["status"] == "invalid" and "solver.dt = 4e-06" in row["message"]
            assert row["final_error"] is None
            continue
        m = ehsa.simulate(ehsa.load_scenario("pcomg2", overrides)).metrics
        assert row["status"] == "ok"
        assert row["final_error"] == m["final_error"] and row["rest_time"] == m["rest_time"]
        assert row["velocity_reversals"] == m["velocity_reversals"]


def test_chunking_and_workers_do_not_change_the_table(study, tmp_path):
    serial = rows(run_sweep(study, tmp_path / "a", workers=1, chunk=1))
    parallel = rows(run_sweep(study, tmp_path / "b", workers=2, chunk=5))
    assert serial == parallel


def test_default_chunks_are_large_and_leave_every_worker_several():
    pending = [range(1000)]
    assert [len(c) for c in _chunks(pending, None, 1)] == [256, 256, 256, 232]
    for workers in (2, 3, 16):
        chunks = _chunks(pending, None, workers)
        assert [r for c in chunks for r in c] == list(range(1000))
        assert len(chunks) >= CHUNKS_PER_WORKER * workers and max(map(len, chunks)) <= DEFAULT_CHUNK
    assert _chunks([range(3)], None, 8) == [range(1), range(1, 2), range(2, 3)]
    assert [len(c) for c in _chunks([range(10)], 4, 2)] == [4, 4, 2]
    gaps = [range(3), range(5, 7), range(9, 10)]
    assert _chunks(gaps, 2, 1) == [range(2), range(2, 3), range(5, 7), range(9, 10)]  # never across a gap


def test_chunks_keeping_long_traces_are_smaller(tmp_path):
    from ehsa.jobs import TRACE_CHUNK_BYTES

    names = [n for n in ehsa.simulate("pcomg2").channels if n != "t"]  # every trace of the servo
    path = tmp_path / "long.toml"
    path.write_text(
        f'scenario = "pcomg2"\nseed = 1\ntraces = {{names = {names!r}}}\n'
        '[overrides]\n"solver.output_dt" = 1e-6\n'.replace("'", '"')
    )
    sweep = load_sweep(path)
    per_run = 8 * 60001 * (len(names) + 1)  # every step of 0.06 s at 1e-6 s, each trace and t
    assert sweep.largest_chunk == TRACE_CHUNK_BYTES // per_run < DEFAULT_CHUNK
    assert max(map(len, _chunks([range(1000)], None, 1, sweep.largest_chunk))) == sweep.largest_chunk


def test_an_interrupted_sweep_resumes_without_recomputing(study, tmp_path):
    out = tmp_path / "out"
    calls = []

    def crash_after_two_chunks(runs):
        calls.append(runs)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, out, workers=1, chunk=4, progress=crash_after_two_chunks)
    assert finished_runs(out) == set(range(8))  # two whole chunks kept
    assert not (out / "runs.parquet").exists()
    resumed = []
    table = run_sweep(study, out, workers=1, chunk=4, resume=True, progress=resumed.append)
    assert resumed == [4]  # only the missing chunk ran
    assert rows(table) == rows(run_sweep(study, tmp_path / "fresh", workers=1))


def test_a_killed_sweep_keeps_its_finished_chunks_and_resumes_only_the_rest(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "long.toml"
    path.write_text(
        'scenario = "pcomg2"\nseed = 3\nsamples = 200\nmetrics = ["final_error"]\n'
        '[overrides]\n"solver.duration" = 0.6\n'  # about 20 ms a run
        '[parameters]\n"servovalve.flow_gain" = {distribution = "uniform", low = 0.19, high = 0.21}\n'
    )
    out = tmp_path / "out"
    sweep = subprocess.Popen(
        [sys.executable, "-m", "ehsa", "sweep", str(path), "--out", str(out), "--chunk", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while len(list((out / "parts").glob("part-*.arrow"))) < 3 and sweep.poll() is None:
        time.sleep(0.005)
    sweep.send_signal(signal.SIGKILL)
    assert sweep.wait(timeout=600) == -signal.SIGKILL  # killed mid-way, not finished
    kept = {p: p.stat().st_mtime_ns for p in (out / "parts").glob("part-*.arrow")}
    done = finished_runs(out)  # every part file is whole: it reads
    assert 3 <= len(kept) < 100 and len(done) == 2 * len(kept) and not (out / "runs.parquet").exists()
    (out / "parts" / ".part-000000198.arrow.x1y2.tmp").write_bytes(b"half a part")  # as a kill may leave
    resumed = []
    table = rows(run_sweep(load_sweep(path), out, chunk=2, resume=True, progress=resumed.append))
    assert sum(resumed) == 200 - len(done)  # only the missing runs ran
    assert not list((out / "parts").glob(".*"))  # the unfinished part is gone
    assert all(p.stat().st_mtime_ns == mtime for p, mtime in kept.items())  # finished ones untouched
    assert table == rows(run_sweep(load_sweep(path), tmp_path / "uninterrupted"))


def test_a_second_sweep_into_the_same_folder_needs_resume(study, tmp_path):
    run_sweep(study, tmp_path / "out", workers=1)
    with pytest.raises(
        ehsa.ScenarioError, match=r"holds this sweep already; resume it or choose another folder"
    ):
        run_sweep(study, tmp_path / "out", workers=1)


@pytest.mark.parametrize(
    "text, message",
    [
        ('scenario = "pcomg2"\nseed = 1\ncolour = 3\n', r"colour: unknown key"),
        (
            'scenario = "pcomg2"\n[parameters]\n"load.amplitude" = {distribution = "uniform", low = 0.0, high = 1.0}\n',
            r"seed: missing \(a required key with random parameters: load\.amplitude\)",
        ),
        ('scenario = "pcomg2"\nseed = -2\n', r"seed = -2: Input should be greater than or equal to 0"),
        ('scenario = "pcomg2"\nseed = 1\nmetrics = ["speed"]\n', r"metrics: 'speed' is not a metric"),
        (
            'scenario = "pcomg2"\nseed = 1\n[parameters]\n"solver.dt" = []\n',
            r"parameters\.solver\.dt: a grid axis needs at least one value",
        ),
        (
            'scenario = "pcomg2"\nseed = 1\n[parameters]\n"load.amplitude" = {distribution = "cauchy"}\n',
            r"^parameters\.load\.amplitude\.distribution = 'cauchy': must be one of 'uniform', 'normal', 'lognormal'$",
        ),
        (
            'scenario = "pcomg2"\nseed = 1\n[parameters]\n"load.amplitude" = {distribution = "normal", mean = 1.0, std = 0.0}\n',
            r"^parameters\.load\.amplitude\.std = 0\.0: Input should be greater than 0$",
        ),
        (
            'scenario = "pcomg2"\nseed = 1\n[parameters]\n"load.amplitude" = {distribution = "normal", mean = 1.0, std = 1.0, bounds = [2.0, 1.0]}\n',
            r"bounds = \[2\.0, 1\.0\]: must be increasing",
        ),
        (
            'scenario = "pcomg2"\nseed = 1\n[overrides]\n"solver.dt" = 1e-6\n[parameters]\n"solver.dt" = [1e-6]\n',
            r"also in \[overrides\]",
        ),
        ('scenario = "pcomg9"\nseed = 1\n', r"scenario 'pcomg9': neither a preset"),
        (
            'scenario = "pcomg2"\nseed = 1\n[overrides]\n"solver.dt" = 1.0\n',
            r"solver\.duration = 0\.06: must hold at least one step",
        ),
    ],
)
def test_bad_sweep_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ehsa.ScenarioError, match=message):
        load_sweep(path)


def test_sweep_command(tmp_path, study):
    import subprocess
    import sys

    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ehsa",
            "sweep",
            str(study.folder / "study.toml"),
            "--out",
            str(tmp_path / "cli"),
            "--workers",
            "1",
            "--chunk",
            "5",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    assert "12 runs in" in out.stdout
    assert len(rows(tmp_path / "cli" / "runs.parquet")) == 12
    assert len(list((tmp_path / "cli" / "parts").iterdir())) == 3  # 5 + 5 + 2 runs
    zero = subprocess.run(
        [
            sys.executable,
            "-m",
            "ehsa",
            "sweep",
            str(study.folder / "study.toml"),
            "--out",
            str(tmp_path / "zero"),
            "--chunk",
            "0",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert (
        zero.returncode == 2
        and zero.stderr == "ehsa: error: --chunk = 0: must be a whole number ≥ 1 (runs per chunk)\n"
    )
    usage = subprocess.run(
        [sys.executable, "-m", "ehsa", "sweep", "--help"], capture_output=True, text=True, timeout=600
    ).stdout
    assert f"default {DEFAULT_CHUNK}" in " ".join(usage.split()) and f"at least {CHUNKS_PER_WORKER}" in usage
    bad = subprocess.run(
        [sys.executable, "-m", "ehsa", "sweep", str(tmp_path / "none.toml")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no such file" in bad.stderr


def test_sweep_report(study, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out"
    table = rows(run_sweep(study, out, workers=1))
    report = subprocess.run(
        [sys.executable, "-m", "ehsa", "sweep-report", str(out), "--metric", "rest_time"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert report.returncode == 0, report.stderr
    assert report.stdout.startswith("12 runs: 6 ok, 6 invalid")
    mean = np.mean([r["final_error"] for r in table if r["status"] == "ok"])
    line = next(l for l in report.stdout.splitlines() if l.startswith("final_error"))
    assert float(line.split()[2]) == pytest.approx(mean, rel=1e-3)
    for name in ("report-histograms.png", "report-scatter.png", "report-map.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    missing = subprocess.run(
        [sys.executable, "-m", "ehsa", "sweep-report", str(tmp_path / "none")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "ehsa", "sweep-report", str(out), "--metric", "speed"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert bad.returncode == 2 and "--metric = 'speed': must be one of" in bad.stderr


def test_the_map_of_a_grid_is_the_mean_of_each_points_runs(study, tmp_path):
    from ehsa import SweepTable
    from ehsa.plotting import plot_sweep_map

    out = tmp_path / "out"
    table = SweepTable.read(run_sweep(study, out).parent)
    figure = plot_sweep_map(table, "final_error", "friction.static_force", "solver.dt")
    drawn = figure.axes[0].collections[0].get_array().reshape(2, 2) * 1e-6  # [dt, static force], µm → m
    for i, dt in enumerate([1e-6, 4e-6]):
        for j, force in enumerate([1800.0, 2200.0]):
            cell = [
                r["final_error"]
                for r in rows(out / "runs.parquet")
                if r["status"] == "ok" and r["solver.dt"] == dt and r["friction.static_force"] == force
            ]
            if cell:
                assert drawn[i, j] == pytest.approx(np.mean(cell), rel=1e-12)
            else:  # dt = 4e-6 is above the stability limit: every run invalid, no value
                assert dt == 4e-6 and not np.isfinite(drawn[i, j])
    scattered = plot_sweep_map(table, "final_error", "servovalve.flow_gain", "load.amplitude")
    valued, missing = scattered.axes[0].collections  # the invalid runs as open grey points
    assert len(valued.get_offsets()) == len(table.ok) and len(missing.get_offsets()) == 6


def test_report_options_are_checked_before_anything_is_written(study, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out"
    run_sweep(study, out)
    for options, message in [
        (
            ["--x", "load.time"],
            "--x = 'load.time': must be a numeric swept parameter (friction.static_force, ",
        ),
        (["--x", "solver.dt", "--y", "solver.dt"], "--x = --y = 'solver.dt': the map needs two different"),
        (
            ["--metric", "speed"],
            "--metric = 'speed': must be one of final_error, rest_time, velocity_reversals",
        ),
    ]:
        bad = subprocess.run(
            [sys.executable, "-m", "ehsa", "sweep-report", str(out), *options],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert bad.returncode == 2 and message in bad.stderr and bad.stderr.count("\n") == 1
        assert not list(out.glob("report-*.png")) and bad.stdout == ""


def test_a_dask_cluster_gives_the_local_table(study, tmp_path):
    """A real scheduler and two worker processes on 127.0.0.1, started here."""
    from distributed import LocalCluster

    local = rows(run_sweep(study, tmp_path / "local", workers=1))
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = rows(run_sweep(study, tmp_path / "dask", chunk=3, scheduler=cluster.scheduler_address))
    assert remote == local


def test_an_absent_scheduler_is_a_clear_error(study, tmp_path):
    with pytest.raises(
        ehsa.ScenarioError, match=r"^scheduler = 'tcp://127\.0\.0\.1:1': no Dask scheduler answers"
    ):
        run_sweep(study, tmp_path / "out", scheduler="tcp://127.0.0.1:1")


TRACED = """scenario = "pcomg2"
seed = 5
traces = {names = ["xj", "ff"], every = 3}
[overrides]
"solver.duration" = 0.01
[parameters]
"friction.static_force" = [1000.0, 1500.0, 2500.0]
"sensor.noise" = [0.0, 1e-7]
"""


def test_kept_traces_are_the_runs_decimated_traces(tmp_path):
    from ehsa import read_traces

    path = tmp_path / "traced.toml"
    path.write_text(TRACED)
    sweep = load_sweep(path)
    table = rows(run_sweep(sweep, tmp_path / "out", chunk=4))
    ok = [r["run"] for r in table if r["status"] == "ok"]
    assert ok == [2, 3, 4, 5]  # static force 1000 N < the dynamic 1400 N: invalid
    kept = read_traces(tmp_path / "out")
    assert list(kept) == ok
    for run in ok:  # noiseless runs go to the batch core, noisy ones one by one
        r = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 0.01, **sweep.parameters_of(run)}))
        assert sorted(kept[run]) == ["ff", "t", "xj"]
        # output rows 0, 3, …, 999 (steps 0 … 9990) and always the last step, 10 000
        for name in ("t", "xj", "ff"):
            assert np.array_equal(kept[run][name], np.append(r.channels[name][::3], r.channels[name][-1]))
    assert list(read_traces(tmp_path / "out", runs=[4])) == [4]
    spawned = read_traces(run_sweep(sweep, tmp_path / "spawned", workers=2).parent)
    assert all(np.array_equal(spawned[run][n], kept[run][n]) for run in ok for n in kept[run])


def test_kept_traces_survive_an_interruption(tmp_path):
    from ehsa import read_traces

    path = tmp_path / "traced.toml"
    path.write_text(TRACED)
    sweep, out = load_sweep(path), tmp_path / "out"

    def crash(runs):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, chunk=3, progress=crash)
    run_sweep(sweep, out, chunk=2, resume=True)
    assert list(read_traces(out)) == [2, 3, 4, 5]
    with pytest.raises(ehsa.ScenarioError, match=r"traces\.parquet' does not exist"):
        read_traces(tmp_path / "elsewhere")


def test_unknown_trace_name(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('scenario = "pcomg2"\nseed = 5\ntraces = {names = ["speed"]}\n')
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"traces\.names: 'speed' is not a trace of this sweep's runs \(allowed: com, xj",
    ):
        load_sweep(path)


def test_the_example_sweep_is_the_guides_one_and_valid():
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    example = root / "examples" / "fault-map.toml"
    guide = (root / "docs" / "guide" / "sweeps.md").read_text(encoding="utf-8")
    shown = next(
        block
        for block in re.findall(r"```toml\n(.*?)```", guide, re.S)
        if "degradation.torque_motor_loss" in block
    )
    assert tomllib.loads(shown) == tomllib.loads(example.read_text(encoding="utf-8"))
    sweep = load_sweep(example)
    assert sweep.runs == 6 * 6 * 4 and sweep.base.source == "pcarg2"


@pytest.mark.parametrize(
    "options, message",
    [
        ({"traces": ["speed"]}, r"traces: 'speed' is not a trace \(allowed: com, xj, dxj"),
        ({"traces": ["t"]}, r"traces: 't' is not a trace"),
        ({"traces": ["xj"], "every": 0}, r"every = 0: must be a whole number ≥ 1"),
        ({"traces": ["xj"], "every": 1.5}, r"every = 1\.5: must be a whole number ≥ 1"),
    ],
)
def test_simulate_many_checks_its_arguments(options, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.simulate_many([ehsa.load_scenario("pcomg2")], **options)
