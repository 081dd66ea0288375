"""A sweep folder belongs to one sweep; every valid sweep completes; nothing is dropped
without a word; a cluster or a worker that fails gives one clear line."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

import ehsa
from ehsa import load_sweep, read_traces, run_sweep

BASE = """scenario = "pcomg2"
seed = 4
samples = 2
metrics = ["final_error", "rest_time"]
[overrides]
"solver.duration" = 0.01
[parameters]
"friction.static_force" = [1800.0, 2200.0]
"servovalve.flow_gain" = {distribution = "uniform", low = 0.19, high = 0.21}
"""


def sweep_file(folder, name="sweep.toml", text=BASE):
    path = folder / name
    path.write_text(text)
    return load_sweep(path)


def rows(path):
    return pq.read_table(path).to_pylist()


def interrupted(sweep, out, chunk=2):
    """``sweep`` stopped after its first chunk."""

    def stop(runs):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, chunk=chunk, progress=stop)


@pytest.mark.parametrize(
    "change, differs",
    [
        (lambda t: t.replace("[1800.0, 2200.0]", "[1800.0, 2400.0]"), "parameters"),
        (lambda t: t.replace('scenario = "pcomg2"', 'scenario = "pcarg2"'), "scenario, base"),
        (lambda t: t.replace('["final_error", "rest_time"]', '["final_error"]'), "metrics"),
        (lambda t: t.replace("seed = 4", "seed = 5"), "seed"),
        (lambda t: t.replace("0.01", "0.02"), "base, overrides"),
    ],
)
def test_a_resume_with_another_sweep_is_refused(tmp_path, change, differs):
    out = tmp_path / "out"
    interrupted(sweep_file(tmp_path), out)
    other = sweep_file(tmp_path, "other.toml", change(BASE))
    with pytest.raises(
        ehsa.ScenarioError,
        match=rf"^out = '.*out': holds another sweep's results \(not the same: {differs}\)",
    ):
        run_sweep(other, out, resume=True)
    finished = sorted(p.name for p in (out / "parts").iterdir())
    assert finished == ["part-000000000000.arrow"]  # nothing of the other sweep was written


def test_a_changed_scenario_file_is_another_sweep(tmp_path):
    (tmp_path / "case.toml").write_text("[command]\namplitude = 2e-4\n")
    text = BASE.replace('scenario = "pcomg2"', 'scenario = "case.toml"')
    out = tmp_path / "out"
    interrupted(sweep_file(tmp_path, text=text), out)
    (tmp_path / "case.toml").write_text("[command]\namplitude = 3e-4\n")  # same name, other content
    with pytest.raises(ehsa.ScenarioError, match=r"holds another sweep's results \(not the same: base\)"):
        run_sweep(sweep_file(tmp_path, text=text), out, resume=True)


def test_a_changed_table_file_is_another_sweep(tmp_path):
    (tmp_path / "load.csv").write_text("0.0,0.0\n0.01,4000.0\n")
    (tmp_path / "case.toml").write_text('[load]\nkind = "table"\nfile = "load.csv"\n')
    text = BASE.replace('scenario = "pcomg2"', 'scenario = "case.toml"')
    out = tmp_path / "out"
    interrupted(sweep_file(tmp_path, text=text), out)
    (tmp_path / "load.csv").write_text("0.0,0.0\n0.01,8000.0\n")
    with pytest.raises(ehsa.ScenarioError, match=r"not the same: signals\)"):
        run_sweep(sweep_file(tmp_path, text=text), out, resume=True)


def test_traces_cannot_be_added_on_resume(tmp_path):
    out = tmp_path / "out"
    interrupted(sweep_file(tmp_path), out)
    traced = sweep_file(
        tmp_path, "traced.toml", BASE.replace("samples = 2", 'samples = 2\ntraces = {names = ["xj"]}')
    )
    with pytest.raises(
        ehsa.ScenarioError, match=r"it kept no traces, and traces cannot be added to finished runs"
    ):
        run_sweep(traced, out, resume=True)


def test_a_finished_folder_is_not_returned_for_another_sweep(tmp_path):
    out = tmp_path / "out"
    run_sweep(sweep_file(tmp_path), out)
    other = sweep_file(tmp_path, "other.toml", BASE.replace("seed = 4", "seed = 9"))
    with pytest.raises(ehsa.ScenarioError, match=r"holds another sweep's results"):
        run_sweep(other, out, resume=True)


def test_a_folder_of_something_else_is_refused(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(
        ehsa.ScenarioError, match=r"not empty and not a sweep's folder \(it holds notes\.txt\)"
    ):
        run_sweep(sweep_file(tmp_path), tmp_path / "out")


def test_a_refused_sweep_leaves_no_folder(tmp_path):
    huge = sweep_file(tmp_path, text=BASE.replace("samples = 2", "samples = 1000000000000"))
    with pytest.raises(ehsa.ScenarioError, match=r"would need about .* on disk"):
        run_sweep(huge, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_folder_in_use_is_locked(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(BASE.replace("samples = 2", "samples = 400").replace("0.01", "0.3"))
    out = tmp_path / "out"
    first = subprocess.Popen(
        [sys.executable, "-m", "ehsa", "sweep", str(path), "--out", str(out), "--chunk", "4"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        while not list((out / "parts").glob("part-*")) and first.poll() is None:
            time.sleep(0.01)
        second = subprocess.run(
            [sys.executable, "-m", "ehsa", "sweep", str(path), "--out", str(out), "--resume"],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert second.returncode == 2 and second.stderr.count("\n") == 1
        assert f"--out = '{out}': in use by another ehsa sweep (pid {first.pid})" in second.stderr
    finally:
        first.kill()
        first.wait()
    table = rows(run_sweep(load_sweep(path), out, resume=True))  # the lock ended with its process
    assert [r["run"] for r in table] == list(range(800))


MIXED = """scenario = "pcomg2"
[overrides]
"solver.duration" = 0.005
"friction.model" = "karnopp"
[parameters]
"friction.static_force" = [1800, 2200.5]
"friction.velocity_threshold" = ["auto", 1e-4]
"sensor.seed" = [1, 2]
"""


def test_mixed_axes_complete_with_types_decided_once(tmp_path):
    sweep = sweep_file(tmp_path, text=MIXED)  # no seed: nothing is random
    out = tmp_path / "out"
    interrupted(sweep, out, chunk=2)  # the first part holds only "auto" and the int 1800
    table = pq.read_table(run_sweep(sweep, out, chunk=1, resume=True))
    types = {f.name: str(f.type) for f in table.schema}
    assert types["friction.static_force"] == "double" and types["sensor.seed"] == "int64"
    assert types["friction.velocity_threshold"] == "string" and types["seed"] == "int64"
    assert table.column("friction.velocity_threshold").to_pylist()[:4] == ["auto", "auto", "0.0001", "0.0001"]
    assert table.column("status").to_pylist() == ["ok"] * 8
    direct = ehsa.simulate(
        ehsa.load_scenario(
            "pcomg2",
            {
                "solver.duration": 0.005,
                "friction.model": "karnopp",
                "friction.static_force": 2200.5,
                "friction.velocity_threshold": 1e-4,
                "sensor.seed": 2,
            },
        )
    )
    assert table.column("final_error").to_pylist()[-1] == direct.metrics["final_error"]


def test_a_run_whose_trim_fails_is_a_row(tmp_path):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcarg2"\n[overrides]\n"solver.duration" = 0.005\n'
        '"solver.initial_state" = "trim"\n[parameters]\n'
        '"load.amplitude" = [1000.0, 30000.0, 2000.0]\n',
    )
    table = rows(run_sweep(sweep, tmp_path / "out"))
    assert [r["status"] for r in table] == ["ok", "invalid", "ok"]
    assert table[1]["message"].startswith(
        "solver.initial_state = 'trim': no equilibrium at t = 0: "
        "the load 3e+04 N exceeds the jack's largest force"
    )
    assert table[1]["final_error"] is None and table[0]["final_error"] is not None


def test_a_run_that_diverges_is_a_row(tmp_path):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2"\n[overrides]\n"solver.duration" = 0.005\n'
        '"actuator.end_stops" = "elastic"\n[parameters]\n'
        '"actuator.aerodynamic_stiffness" = [0.0, -1e12]\n',
    )
    table = rows(run_sweep(sweep, tmp_path / "out"))
    assert [r["status"] for r in table] == ["ok", "invalid"]
    assert table[1]["message"].startswith("the state became non-finite at step ")
    assert "likely cause: actuator.aerodynamic_stiffness = -1000000000000.0" in table[1]["message"]


@pytest.mark.parametrize(
    "text, message",
    [
        (
            'scenario = "pcomg2"\n[parameters]\n"friction.statc_force" = [1.0]\n',
            r"^parameters\.friction\.statc_force: unknown key 'statc_force' of \[friction\] \(allowed: model, static_force",
        ),
        (
            'scenario = "pcomg2"\n[parameters]\n"frction.static_force" = [1.0]\n',
            r"^parameters\.frction\.static_force: unknown table 'frction'",
        ),
        (
            'scenario = "pcomg2"\n[parameters]\n"command.frequency" = [1.0]\n',
            r"^parameters\.command\.frequency: unknown key 'frequency' of \[command\] \(allowed: kind, initial, amplitude, time\)",
        ),
        (
            'scenario = "pcomg2"\ntraces = {names = ["x"]}\n',
            r"^traces\.names: 'x' is not a trace of this sweep's runs \(allowed: com, xj",
        ),
        (
            'scenario = "pcomg2"\ntraces = {names = ["p1"]}\n',
            r"^traces\.names: 'p1' is not a trace of this sweep's runs",
        ),
        (
            'scenario = "coulomb-oscillator"\nmetrics = ["final_error"]\n',
            r"^metrics: 'final_error' is not a metric of a 'mechanism' scenario \(allowed: final_position",
        ),
        (
            'scenario = "pcomg2"\n[parameters]\n"load.amplitude" = {low = 1.0, high = 2.0}\n',
            r"^parameters\.load\.amplitude\.distribution = None: must be one of 'uniform', 'normal', 'lognormal'$",
        ),
        (
            'scenario = "pcomg2"\n[parameters]\n"load.amplitude" = 5\n',
            r"^parameters\.load\.amplitude = 5: must be a list of values",
        ),
        (
            'scenario = "pcomg2"\n[parameters]\n"load.amplitude" = [1.0]\ntraces = {names = ["xj"]}\n',
            r"^parameters\.traces: not a dotted scenario key \(a key written after \[parameters\] belongs",
        ),
    ],
)
def test_nothing_is_dropped_without_a_word(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ehsa.ScenarioError, match=message) as caught:
        load_sweep(path)
    assert "tagged-union" not in str(caught.value) and "function-after" not in str(caught.value)


def test_a_compressible_sweep_keeps_the_chamber_pressures(tmp_path):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2"\ntraces = {names = ["p1", "p2"]}\n'
        '[overrides]\n"solver.duration" = 0.002\n"actuator.fluid" = "compressible"\n',
    )
    run_sweep(sweep, tmp_path / "out")
    kept = read_traces(tmp_path / "out")[0]
    direct = ehsa.simulate(sweep.base)
    assert np.array_equal(kept["p1"], direct.p1) and np.array_equal(kept["p2"], direct.p2)


def test_a_missing_trace_part_is_an_error(tmp_path):
    sweep = sweep_file(tmp_path, text=BASE.replace("samples = 2", 'samples = 2\ntraces = {names = ["xj"]}'))
    out = tmp_path / "out"
    interrupted(sweep, out)
    next((out / "trace-parts").iterdir()).unlink()
    with pytest.raises(
        ehsa.ScenarioError, match=r"trace part '.*part-000000000000\.arrow' is missing for runs 0–1; delete"
    ):
        run_sweep(sweep, out, resume=True)


@pytest.mark.parametrize("damage", [b"", b"not an arrow file"])
def test_a_damaged_part_names_the_file_to_delete(tmp_path, damage):
    sweep, out = sweep_file(tmp_path), tmp_path / "out"
    interrupted(sweep, out)
    part = next((out / "parts").iterdir())
    part.write_bytes(damage)
    with pytest.raises(ehsa.ScenarioError, match=rf"part file '{part}' is damaged .*; delete it and resume"):
        run_sweep(sweep, out, resume=True)
    part.unlink()
    assert [r["run"] for r in rows(run_sweep(sweep, out, resume=True))] == [0, 1, 2, 3]


def test_the_table_holds_only_the_kinds_metrics_and_needs_no_seed_without_draws(tmp_path):
    servo = sweep_file(tmp_path, text='scenario = "pcomg2"\n[overrides]\n"solver.duration" = 0.002\n')
    bench = sweep_file(
        tmp_path, "bench.toml", 'scenario = "coulomb-oscillator"\n[overrides]\n"solver.duration" = 0.01\n'
    )
    servo_columns = pq.read_table(run_sweep(servo, tmp_path / "servo")).column_names
    bench_columns = pq.read_table(run_sweep(bench, tmp_path / "bench")).column_names
    from ehsa.metrics import KIND_METRICS

    assert servo_columns == ["run", "seed", "status", "message", *KIND_METRICS["ehsa"]]
    assert bench_columns == ["run", "seed", "status", "message", *KIND_METRICS["mechanism"]]


def test_the_manifest_records_the_resolved_sweep(tmp_path):
    sweep = sweep_file(tmp_path)
    run_sweep(sweep, tmp_path / "out")
    manifest = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert manifest["ehsa_version"] == ehsa.__version__
    assert manifest["sweep"]["base"] == json.loads(json.dumps(sweep.base.to_dict()))
    assert manifest["sweep"]["parameters"]["friction.static_force"] == [1800.0, 2200.0]


# -------------------------------------------------------------- Dask and workers
@pytest.mark.parametrize(
    "address, message",
    [
        (
            "http://127.0.0.1:8786",
            r"^scheduler = 'http://127\.0\.0\.1:8786': must be a Dask scheduler address, tcp://HOST:PORT",
        ),
        ("tcp://127.0.0.1:99999", r"must be a Dask scheduler address"),
        ("127.0.0.1", r"must be a Dask scheduler address"),
    ],
)
def test_a_bad_scheduler_address_is_one_line(tmp_path, address, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        run_sweep(sweep_file(tmp_path), tmp_path / "out", scheduler=address)


def test_something_that_is_not_a_scheduler_is_refused_within_the_timeout(tmp_path):
    """An HTTP server answers a Dask handshake with nothing: without a watch, the client
    waits for minutes."""
    server = subprocess.Popen(
        [sys.executable, "-m", "http.server", "0", "--bind", "127.0.0.1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        port = int(server.stdout.readline().split("port ")[1].split()[0])
        start = time.monotonic()
        with pytest.raises(
            ehsa.ScenarioError, match=rf"scheduler = 'tcp://127\.0\.0\.1:{port}': no Dask scheduler answers"
        ):
            run_sweep(sweep_file(tmp_path), tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}", timeout=3)
        assert time.monotonic() - start < 30  # the stated timeout (and the watch's margin), not minutes
    finally:
        server.kill()
        server.wait()


def test_a_cluster_that_loses_its_workers_stops_the_sweep_within_the_timeout(tmp_path):
    from distributed import LocalCluster

    sweep = sweep_file(tmp_path, text=BASE.replace("samples = 2", "samples = 100").replace("0.01", "0.2"))
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:

        def kill_the_workers(runs):
            for worker in list(cluster.workers.values()):
                os.kill(worker.process.pid, signal.SIGKILL)  # the nanny's worker process
            cluster.scale(0)

        with pytest.raises(
            ehsa.ScenarioError, match=r"scheduler = .*(no worker for 5 s|a chunk failed on the cluster)"
        ):
            run_sweep(
                sweep,
                tmp_path / "out",
                chunk=10,
                scheduler=cluster.scheduler_address,
                timeout=5,
                progress=kill_the_workers,
            )
    kept = list((tmp_path / "out" / "parts").iterdir())
    assert kept  # the finished chunk stays, for a resume


def test_spawned_workers_end_with_their_parent(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(BASE.replace("samples = 2", "samples = 400").replace("0.01", "0.3"))
    parent = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ehsa",
            "sweep",
            str(path),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "2",
            "--chunk",
            "2",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while not list((tmp_path / "out" / "parts").glob("part-*")) and parent.poll() is None:
        time.sleep(0.01)
    children = [
        int(pid)
        for pid in subprocess.run(
            ["pgrep", "-P", str(parent.pid)], capture_output=True, text=True
        ).stdout.split()
    ]
    assert children
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 30
    while (
        any(os.path.exists(f"/proc/{pid}") and _alive(pid) for pid in children)
        and time.monotonic() < deadline
    ):
        time.sleep(0.1)
    assert not any(os.path.exists(f"/proc/{pid}") and _alive(pid) for pid in children)


def _alive(pid: int) -> bool:
    """A process that exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize(
    "axis",
    [
        '"controller.current_limit" = [0.01, 1e308]',  # trim's equation out of reach
        '"servovalve.feedback_spring" = [1000.0, 5e-324]',  # diverges; its cause still named
        '"command.time" = [0.0, 1e308]',
        '"actuator.piston_area" = [1e-3, 1e200]',
    ],
)
def test_whatever_fails_in_one_run_is_its_row(tmp_path, axis):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcarg2"\n[overrides]\n"solver.duration" = 0.002\n'
        '"solver.initial_state" = "trim"\n"servovalve.dynamics" = "second-order"\n'
        f'"controller.kind" = "pid"\n[parameters]\n{axis}\n',
    )
    table = rows(run_sweep(sweep, tmp_path / "out"))
    assert table[0]["status"] == "ok"
    assert len(table) == 2 and table[1]["status"] in ("ok", "invalid") and table[1]["message"] is not None


def test_an_event_run_that_fails_is_its_row(tmp_path):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2"\n[overrides]\n"solver.duration" = 0.002\n'
        '"solver.method" = "event"\n[parameters]\n"command.time" = [0.0, 5e-324]\n',
    )
    table = rows(run_sweep(sweep, tmp_path / "out"))
    assert [r["status"] for r in table] == ["ok", "invalid"]
    assert table[1]["message"].startswith("solver.method = 'event': the exact solution cannot follow")


def test_seeds_beyond_int64_and_dates_complete(tmp_path):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2"\n[overrides]\n"solver.duration" = 0.001\n'
        '[parameters]\n"sensor.seed" = [0, 99999999999999999999]\n'
        '"command.initial" = [0.0, 1979-05-27]\n',
    )
    table = pq.read_table(run_sweep(sweep, tmp_path / "out"))
    assert table.column("sensor.seed").to_pylist() == [
        "0",
        "0",
        "99999999999999999999",
        "99999999999999999999",
    ]
    assert table.column("command.initial").to_pylist()[1] == '"1979-05-27"'
    assert table.column("status").to_pylist() == ["ok", "invalid", "ok", "invalid"]  # a date is no number
    too_big = tmp_path / "seed.toml"
    too_big.write_text('scenario = "pcomg2"\nseed = 99999999999999999999\n')
    with pytest.raises(ehsa.ScenarioError, match=r"^seed = 99999999999999999999: Input should be less than"):
        load_sweep(too_big)


def test_a_truncated_normal_far_in_its_upper_tail_is_drawn_exactly(tmp_path):
    """Bounds at 8σ and 9σ: Φ there is 1 − 6e-16, so drawing by Φ⁻¹ near 1 loses every
    digit; drawn in the mirrored lower tail, the draws fill the interval with the
    truncated law's mean."""
    from scipy.stats import truncnorm

    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2"\nseed = 1\nsamples = 2000\n[parameters]\n'
        '"command.amplitude" = {distribution = "normal", mean = 0.0, std = 1e-5, '
        "bounds = [8e-5, 9e-5]}\n",
    )
    draws = np.array([sweep.parameters_of(r)["command.amplitude"] for r in range(sweep.runs)])
    assert np.all((draws >= 8e-5) & (draws <= 9e-5)) and len(set(draws)) == 2000
    assert draws.mean() == pytest.approx(1e-5 * truncnorm.mean(8, 9), rel=2e-3)
    lower = sweep_file(
        tmp_path,
        "lower.toml",
        text='scenario = "pcomg2"\nseed = 1\nsamples = 2000\n[parameters]\n'
        '"command.amplitude" = {distribution = "normal", mean = 0.0, std = 1e-5, '
        "bounds = [-9e-5, -8e-5]}\n",
    )
    mirrored = np.array([lower.parameters_of(r)["command.amplitude"] for r in range(lower.runs)])
    assert mirrored.mean() == pytest.approx(-draws.mean(), rel=2e-3)


def test_a_warning_goes_in_its_runs_message(tmp_path, capfd):
    sweep = sweep_file(
        tmp_path,
        text='scenario = "pcomg2-mv"\n[overrides]\n"solver.duration" = 0.002\n'
        '[parameters]\n"friction.viscous_gain" = [1e6, 2e7]\n',
    )
    table = rows(run_sweep(sweep, tmp_path / "out"))
    assert [r["status"] for r in table] == ["ok", "ok"]
    assert table[0]["message"] == "" and table[1]["message"].startswith(
        "warning: solver.dt = 1e-06: at or above"
    )
    assert "StabilityWarning" not in capfd.readouterr().err


def test_the_order_of_the_axes_is_part_of_the_sweep(tmp_path):
    out = tmp_path / "out"
    two = BASE.replace(
        '"friction.static_force" = [1800.0, 2200.0]',
        '"friction.static_force" = [1800.0, 2200.0]\n"load.amplitude" = [0.0, 100.0]',
    )
    interrupted(sweep_file(tmp_path, text=two), out)
    swapped = two.replace(
        '"friction.static_force" = [1800.0, 2200.0]\n"load.amplitude" = [0.0, 100.0]',
        '"load.amplitude" = [0.0, 100.0]\n"friction.static_force" = [1800.0, 2200.0]',
    )
    with pytest.raises(ehsa.ScenarioError, match=r"not the same: axes"):
        run_sweep(sweep_file(tmp_path, "swapped.toml", swapped), out, resume=True)


def test_override_tables_are_dotted_keys_and_empty_metrics_are_refused(tmp_path):
    nested = sweep_file(tmp_path, text='scenario = "pcomg2"\n[overrides.solver]\nduration = 0.002\n')
    assert nested.base.solver.duration == 0.002
    (tmp_path / "empty.toml").write_text('scenario = "pcomg2"\nmetrics = []\n')
    with pytest.raises(ehsa.ScenarioError, match=r"^metrics = \[\]: keeps no metric"):
        load_sweep(tmp_path / "empty.toml")


def test_a_bad_scheduler_is_refused_before_the_folder_is_touched(tmp_path):
    with pytest.raises(ehsa.ScenarioError, match="must be a Dask scheduler address"):
        run_sweep(sweep_file(tmp_path), tmp_path / "out", scheduler="tcp://127.0.0.1:0")
    assert not (tmp_path / "out").exists()


def test_a_listener_that_never_answers_is_refused_within_the_timeout(tmp_path):
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(5)  # accepts, never speaks
    try:
        start = time.monotonic()
        with pytest.raises(ehsa.ScenarioError, match="no Dask scheduler answers"):
            run_sweep(
                sweep_file(tmp_path),
                tmp_path / "out",
                timeout=3,
                scheduler=f"tcp://127.0.0.1:{listener.getsockname()[1]}",
            )
        assert time.monotonic() - start < 8
    finally:
        listener.close()
    assert not (tmp_path / "out" / "sweep.json").exists()
