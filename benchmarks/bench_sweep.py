"""Throughput of sweeps: 1000 runs of pcomg2 (0.06 s, 6·10⁴ steps each).

Prints runs per second on one core; on all cores, as the batch core's numba threads in
one process (the default of ``ehsa sweep``), also keeping two decimated traces per run,
and as one single-threaded process per core (``--workers``); and on a Dask cluster of
local workers (one per core), both as started (each worker imports ehsa and loads the
compiled core) and once warm, as an existing cluster is. Parallel efficiency = one-core time / (cores × time).

The per-run overhead is what a one-core sweep spends beyond the compiled stepping, timed
inside that same sweep (every call of the batch core is timed), relative to the
stepping: drawing the parameters, validating each run's scenario, building the
coefficients, writing the part files and compacting them.

Targets (issue 5): efficiency ≥ 85 %; overhead ≤ 5 %. The machine is shared, so the
one-core and all-cores sweeps are timed alternately, three times each, and the best of
each is kept.

Run: ``python benchmarks/bench_sweep.py [--runs N]``
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

import numba

import ehsa
from ehsa.core import stepping as kernel
from ehsa.sweep import load_sweep, run_sweep

SWEEP = """scenario = "pcomg2"
seed = 1
samples = {runs}
metrics = ["final_error", "rest_time"]
{traces}
[parameters]
"servovalve.flow_gain" = {{distribution = "normal", mean = 0.2, std = 0.005}}
"""
TRACES = 'traces = {names = ["xj", "p12"], every = 10}'  # 601 rows a run


class TimedCore:
    """``kernel.run_batch`` with a stopwatch: the seconds spent in the compiled stepping."""

    def __init__(self):
        self.run_batch = kernel.run_batch
        self.seconds = 0.0

    def __call__(self, *args):
        start = time.perf_counter()
        try:
            return self.run_batch(*args)
        finally:
            self.seconds += time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runs, cores = args.runs, os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        sweep = sweep_of(folder, "sweep", runs)
        run_sweep(sweep_of(folder, "warm", 2 * cores), folder / "warm")  # compile or load the cache
        serial = []
        counter = 0

        def timed_sweep(threads: int, sweep=sweep, **options) -> tuple[float, float]:
            """Wall time of a sweep into a new folder, and the stepping's share of it."""
            nonlocal counter
            counter += 1
            numba.set_num_threads(threads)
            core = kernel.run_batch = TimedCore()
            try:
                start = time.perf_counter()
                run_sweep(sweep, folder / f"out-{counter}", **options)
                return time.perf_counter() - start, core.seconds
            finally:
                kernel.run_batch = core.run_batch
                numba.set_num_threads(cores)

        for _ in range(args.repeats):
            serial.append(("one", *timed_sweep(1)))
            serial.append(("threads", *timed_sweep(cores)))
        one, stepping = min((t, s) for name, t, s in serial if name == "one")
        threads = min(t for name, t, _ in serial if name == "threads")
        traced = sweep_of(folder, "traced", runs, TRACES)
        with_traces = min(timed_sweep(cores, sweep=traced)[0] for _ in range(2))
        processes, _ = timed_sweep(cores, workers=cores)
        from distributed import LocalCluster

        with LocalCluster(
            n_workers=cores, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cluster:
            address = cluster.scheduler_address
            dask_cold, _ = timed_sweep(cores, scheduler=address)
            dask_warm = min(timed_sweep(cores, scheduler=address)[0] for _ in range(2))

    def line(label: str, seconds: float, note: str = "") -> None:
        print(
            f"{label:34s}{runs / seconds:8.1f} runs/s   efficiency {one / seconds / cores * 100:5.1f} %{note}"
        )

    print(
        f"ehsa {ehsa.__version__}: {runs} runs of pcomg2, {cores} cores, "
        f"best of {args.repeats} for the first two"
    )
    print(f"{'one core':34s}{runs / one:8.1f} runs/s")
    line("all cores (numba threads)", threads, " (target ≥ 85 %)")
    line("all cores, keeping 2 traces", with_traces, " (xj, p12: 601 rows a run)")
    line("all cores (processes, started)", processes)
    line("Dask local workers, started", dask_cold)
    line("Dask local workers, warm", dask_warm)
    print(f"{'stepping alone (in the one-core)':34s}{runs / stepping:8.1f} runs/s")
    print(
        f"{'per-run overhead':34s}{(one - stepping) / stepping * 100:7.1f} %  of the "
        f"stepping, {(one - stepping) / runs * 1e6:.0f} µs a run (target ≤ 5 %)"
    )


def sweep_of(folder: Path, name: str, runs: int, traces: str = ""):
    (folder / f"{name}.toml").write_text(SWEEP.format(runs=runs, traces=traces))
    return load_sweep(folder / f"{name}.toml")


if __name__ == "__main__":
    main()
