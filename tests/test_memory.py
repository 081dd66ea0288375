"""Memory a job would need is checked before it is spent: a job that would not fit is
refused up front, with the size and the key to change, never a MemoryError or a swap
storm. The sizes here are far beyond any machine."""

import subprocess
import sys

import pytest

import ehsa
from ehsa._memory import available_memory, require_memory, size_text


def test_available_memory_is_a_positive_size():
    assert 0 < available_memory() < 2**62


def test_require_memory_names_the_size_and_the_remedy():
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^a test would need 4\.19e\+06 TiB of memory, more than the .* available; lower x$",
    ):
        require_memory(2**62, "a test", "lower x")
    require_memory(1024, "a small job", "nothing")  # fits: no error
    assert size_text(1.5 * 2**30) == "1.5 GiB"


@pytest.mark.parametrize(
    "overrides, remedy",
    [
        ({"solver.duration": 1000.0, "solver.output_dt": 1e-6}, "lower solver.output_dt"),
        (
            {"solver.duration": 1000.0, "solver.output_dt": 1e-6, "sensor.noise": 1e-7},
            "lower solver.output_dt",
        ),
    ],
)
def test_a_run_that_would_not_fit_is_refused_up_front(overrides, remedy):
    scenario = ehsa.load_scenario("pcomg2", overrides)
    with pytest.raises(
        ehsa.ScenarioError,
        match=rf"^a run of \d+ steps with \d+ trace rows would need .* of memory, more than the .* available; {remedy}",
    ):
        ehsa.simulate(scenario)
    with pytest.raises(ehsa.ScenarioError, match=rf"would need .* of memory.*; {remedy}"):
        ehsa.simulate_many([scenario, scenario], traces=["xj"])


@pytest.mark.parametrize(
    "extra",
    [{}, {"sensor.noise": 1e-7}, {"load.kind": "table", "load.times": [0.0, 1.0], "load.values": [0.0, 1.0]}],
)
def test_the_memory_a_run_needs_is_its_kept_traces_not_its_steps(extra):
    from ehsa.simulation import run_memory

    short = ehsa.load_scenario("pcomg2", {"solver.duration": 1.0, "solver.output_dt": 0.5, **extra})
    long = ehsa.load_scenario("pcomg2", {"solver.duration": 1e5, "solver.output_dt": 5e4, **extra})
    assert run_memory(long)[0] == run_memory(short)[0] < 2**20


PEAK_MEMORY = """
import resource, sys, ehsa
scenario = ehsa.load_scenario("pcomg2", {"solver.duration": float(sys.argv[1]), "solver.output_dt": 1e-2})
ehsa.simulate(scenario.updated({"solver.duration": 1e-3}))  # the core compiled or loaded
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
ehsa.simulate(scenario)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
"""


def test_a_long_run_allocates_no_per_step_arrays():
    # 2·10⁷ steps: the signals sampled into arrays alone would be 320 MB
    grown_kib = subprocess.run(
        [sys.executable, "-c", PEAK_MEMORY, "20.0"], capture_output=True, text=True, check=True, timeout=600
    ).stdout
    assert int(grown_kib) < 16 * 1024


def test_a_bench_run_that_would_not_fit_is_refused_up_front():
    with pytest.raises(ehsa.ScenarioError, match=r"would need .* of memory"):
        ehsa.simulate(ehsa.load_scenario("coulomb-oscillator", {"solver.duration": 1e6}))


def test_a_delay_longer_than_the_run_is_refused():
    with pytest.raises(
        ehsa.ScenarioError, match=r"^controller\.delay = 1000\.0: must not exceed solver\.duration = 0\.06"
    ):
        ehsa.load_scenario("pcomg2", {"controller.delay": 1000.0})
    with pytest.raises(
        ehsa.ScenarioError, match=r"^sensor\.delay = 1000\.0: must not exceed solver\.duration"
    ):
        ehsa.load_scenario("pcomg2", {"sensor.delay": 1000.0})


def test_a_friction_map_that_would_not_fit_is_refused():
    out = subprocess.run(
        [sys.executable, "-m", "ehsa", "friction-map", "lugre", "--frequency", "1e-9"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert out.stderr.startswith("ehsa: error: a friction map of 4e+14 steps a loop would need ")
    assert "raise the frequency" in out.stderr


@pytest.mark.parametrize("make", ["fifo", "device", "sparse"])
def test_a_table_file_that_never_ends_is_refused(tmp_path, make):
    import os

    path = tmp_path / "load.csv"
    if make == "fifo":
        os.mkfifo(path)  # a reader of it would wait forever
    elif make == "device":
        path = "/dev/zero"
    else:
        with open(path, "wb") as sparse:  # 8 TiB that take no disk
            sparse.truncate(2**43)
    (tmp_path / "case.toml").write_text(f'[load]\nkind = "table"\nfile = "{path}"\n')
    message = r"would need .* of memory" if make == "sparse" else r": not a file$"
    with pytest.raises(ehsa.ScenarioError, match=rf"load: table signal file '{path}'.*{message}"):
        ehsa.load_scenario(tmp_path / "case.toml")
