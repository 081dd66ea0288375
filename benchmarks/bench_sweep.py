"""Throughput of sweeps: 1000 runs of pcomg2 (0.06 s, 6·10⁴ steps each).

Prints runs per second on one core, on all cores (the batch core's numba threads in one
process, and one single-threaded process per core), and on a Dask cluster of local
workers (one per core), the parallel efficiency, and the per-run overhead: the time a
run takes in a one-core sweep beyond the compiled stepping alone, relative to the
stepping. Targets (issue 5): efficiency ≥ 85 %; overhead ≤ 5 %.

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
from ehsa.simulation import kernel_arguments
from ehsa.sweep import load_sweep, run_sweep

SWEEP = """scenario = "pcomg2"
seed = 1
samples = {runs}
metrics = ["final_error", "rest_time"]
[parameters]
"servovalve.flow_gain" = {{distribution = "normal", mean = 0.2, std = 0.005}}
"""


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    runs = parser.parse_args().runs
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "sweep.toml").write_text(SWEEP.format(runs=runs))
        sweep = load_sweep(folder / "sweep.toml")
        run_sweep(load_sweep_small(folder), folder / "warm", workers=1)  # compile/cache
        args = kernel_arguments(ehsa.load_scenario("pcomg2"))
        numba.set_num_threads(1)
        stepping = min(timed(lambda: kernel.run_steps(*args)) for _ in range(20))
        one = timed(lambda: run_sweep(sweep, folder / "one", workers=1, chunk=50))
        numba.set_num_threads(cores)
        threads = timed(lambda: run_sweep(sweep, folder / "threads", workers=1, chunk=50))
        many = timed(lambda: run_sweep(sweep, folder / "many", workers=cores, chunk=50))
        from distributed import LocalCluster

        with LocalCluster(n_workers=cores, threads_per_worker=1, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            dask = timed(lambda: run_sweep(sweep, folder / "dask", chunk=50,
                                           scheduler=cluster.scheduler_address))
    per_run = one / runs
    print(f"ehsa {ehsa.__version__}: {runs} runs of pcomg2, {cores} cores")
    print(f"{'one core':28s}{runs / one:10.1f} runs/s")
    print(f"{'all cores (numba threads)':28s}{runs / threads:10.1f} runs/s   efficiency "
          f"{one / threads / cores * 100:5.1f} % (target ≥ 85 %)")
    print(f"{'all cores (processes)':28s}{runs / many:10.1f} runs/s   efficiency "
          f"{one / many / cores * 100:5.1f} %")
    print(f"{'Dask, local workers':28s}{runs / dask:10.1f} runs/s   efficiency "
          f"{one / dask / cores * 100:5.1f} %")
    print(f"{'stepping alone':28s}{1 / stepping:10.1f} runs/s")
    print(f"{'per-run overhead':28s}{(per_run - stepping) / stepping * 100:9.1f} %  of the "
          "stepping (target ≤ 5 %)")


def load_sweep_small(folder: Path):
    (folder / "warm.toml").write_text(SWEEP.format(runs=2))
    return load_sweep(folder / "warm.toml")


if __name__ == "__main__":
    main()
