"""Parameter sweeps and Monte Carlo runs of a scenario.

A sweep file (TOML) names a ``scenario`` (preset or path), a ``seed``, the number of
``samples``, the ``metrics`` to keep (default: all), an ``[overrides]`` table of dotted
keys for every run and a ``[parameters]`` table keyed by dotted key, each either a list
(a grid axis; several lists make the full-factorial grid, crossed with the samples) or a
distribution::

    "friction.static_force" = [1800.0, 2000.0, 2200.0]
    "servovalve.flow_gain" = {distribution = "normal", mean = 0.2, std = 0.01, bounds = [0.15, 0.25]}
    "friction.dynamic_force" = {distribution = "lognormal", median = 1400.0, sigma = 0.1}
    "load.amplitude" = {distribution = "uniform", low = 6000.0, high = 10000.0}

Run ``r`` is grid point ``r // samples``, sample ``r % samples``; its random numbers come
from ``numpy.random.default_rng([seed, r])``, so a run is reproducible alone and does not
depend on how the runs are chunked. Bounds truncate a distribution exactly (inverse
CDF of a uniform draw between the bounds' CDF values).

Results: ``DIR/runs.parquet``, one row per run (``run``, ``seed``, ``status``,
``message``, every swept parameter by its dotted key, every kept metric); with
``traces = {names = ["xj", ...], every = k}``, each successful run's traces (every k-th
output row and the last step) in ``DIR/traces.parquet``: one row per run, ``run`` and
``t`` and each name as a list column (:func:`read_traces`). Chunks of runs are written as
Arrow IPC part files under ``DIR/parts/`` and ``DIR/trace-parts/`` (each whole or not at
all) and compacted at the end, so an interrupted sweep keeps every finished chunk and ``resume`` runs only the
missing ones. Chunks run in local processes or on an existing Dask cluster, with the same
table either way.
"""

import itertools
import math
import multiprocessing
import tomllib
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator
from scipy.special import ndtr, ndtri  # the standard normal's CDF and its inverse

from ._io import write_atomically
from ._table import Table
from .errors import ScenarioError
from .result import METRICS


class _Law(Table):
    """A distribution; ``bounds = [low, high]`` truncates it."""

    bounds: list[float] | None = None

    @model_validator(mode="after")
    def _pair(self):
        if self.bounds is not None and len(self.bounds) != 2:
            raise ValueError(f"bounds = {self.bounds!r}: must be [low, high]")
        return self


class Uniform(_Law):
    distribution: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self):
        if not self.low < self.high:
            raise ValueError(f"uniform: low = {self.low!r} must be below high = {self.high!r}")
        return self

    def ppf(self, q):
        return self.low + (self.high - self.low) * q

    def cdf(self, x):
        return min(max((x - self.low) / (self.high - self.low), 0.0), 1.0)


class Normal(_Law):
    distribution: Literal["normal"]
    mean: float
    std: float = Field(gt=0)

    def ppf(self, q):
        return self.mean + self.std * ndtri(q)

    def cdf(self, x):
        return ndtr((x - self.mean) / self.std)


class LogNormal(_Law):
    """By its median and the standard deviation ``sigma`` of its logarithm."""

    distribution: Literal["lognormal"]
    median: float = Field(gt=0)
    sigma: float = Field(gt=0)

    def ppf(self, q):
        return self.median * math.exp(self.sigma * ndtri(q))

    def cdf(self, x):
        return ndtr(math.log(x / self.median) / self.sigma) if x > 0 else 0.0


Distribution = Annotated[Uniform | Normal | LogNormal, Field(discriminator="distribution")]


class KeptTraces(Table):
    """Which traces to keep per run, and every how many output rows."""

    names: list[str] = Field(min_length=1)
    every: int = Field(default=1, ge=1)


class SweepFile(Table):
    """The sweep file's contract (see the module)."""

    scenario: str
    seed: int = Field(ge=0)
    samples: int = Field(default=1, ge=1)
    metrics: list[str] | None = None
    traces: KeptTraces | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    parameters: dict[str, list[Any] | Distribution] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self):
        from .result import TRACES

        traces = [n for n in TRACES if n != "t"]  # t is always kept
        for name in self.traces.names if self.traces else []:
            if name not in traces:
                raise ValueError(f"traces.names: {name!r} is not a trace (allowed: {', '.join(traces)}; "
                                 "t comes with them)")
        for name in self.metrics or []:
            if name not in METRICS:
                raise ValueError(f"metrics: {name!r} is not a metric (allowed: {', '.join(METRICS)})")
        for key, value in self.parameters.items():
            if isinstance(value, list) and not value:
                raise ValueError(f"parameters.{key}: a grid axis needs at least one value")
            if not isinstance(value, list) and value.bounds is not None:
                low, high = value.bounds
                if not low < high or not value.cdf(high) > value.cdf(low):
                    raise ValueError(f"parameters.{key}.bounds = {list(value.bounds)}: must be "
                                     "increasing and hold some probability")
            if key in self.overrides:
                raise ValueError(f"parameters.{key}: also in [overrides]; give it in one place")
        return self


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its file's contract and where relative paths start."""

    spec: SweepFile
    folder: Path

    @cached_property
    def grid_axes(self) -> dict[str, list]:
        return {k: v for k, v in self.spec.parameters.items() if isinstance(v, list)}

    @cached_property
    def distributions(self) -> dict[str, Any]:
        return {k: v for k, v in self.spec.parameters.items() if not isinstance(v, list)}

    @cached_property
    def runs(self) -> int:
        """Number of runs: grid points × samples."""
        return math.prod(len(v) for v in self.grid_axes.values()) * self.spec.samples

    @property
    def metrics(self) -> list[str]:
        return self.spec.metrics or list(METRICS)

    @cached_property
    def _truncations(self) -> dict[str, tuple[float, float]]:
        """Each distribution's CDF at its bounds (0, 1 without bounds)."""
        return {key: (0.0, 1.0) if law.bounds is None else (law.cdf(law.bounds[0]), law.cdf(law.bounds[1]))
                for key, law in self.distributions.items()}

    def parameters_of(self, run: int) -> dict[str, Any]:
        """The swept values of run ``run``: its grid point (the last axis varies
        fastest, as in ``itertools.product``), then draws from its own RNG."""
        if not 0 <= run < self.runs:
            raise ValueError(f"run {run}: outside 0 … {self.runs - 1}")
        axes = self.grid_axes
        point = np.unravel_index(run // self.spec.samples, [len(axis) for axis in axes.values()])
        values = {key: axis[index] for (key, axis), index in zip(axes.items(), point)}
        if self.distributions:
            rng = np.random.default_rng([self.spec.seed, run])
            for key, law in self.distributions.items():
                low, high = self._truncations[key]
                values[key] = float(law.ppf(low + (high - low) * rng.random()))
        return values

    @cached_property
    def base(self):
        """The scenario with the overrides, validated once per process."""
        from .scenario import load_scenario

        return load_scenario(self.scenario_source(), self.spec.overrides)

    @property
    def largest_chunk(self) -> int:
        """The most runs a default chunk holds: :data:`DEFAULT_CHUNK`, fewer where
        their kept traces (as long as the base scenario's) exceed
        :data:`TRACE_CHUNK_BYTES`."""
        kept = self.spec.traces
        if not kept:
            return DEFAULT_CHUNK
        from .result import trace_steps

        solver = self.base.solver
        rows = trace_steps(solver.steps, solver.output_every * kept.every).size
        return max(min(DEFAULT_CHUNK, TRACE_CHUNK_BYTES // (8 * rows * (len(kept.names) + 1))), 1)

    def scenario_source(self) -> str:
        source = self.spec.scenario
        path = Path(source)
        return str(self.folder / path) if source.endswith(".toml") and not path.is_absolute() else source


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; errors name the key, the value and what is allowed."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep {str(path)!r}: no such file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"sweep {str(path)!r}: not valid TOML ({error})") from None
    try:
        sweep = Sweep(SweepFile.model_validate(data), path.resolve().parent)
    except ValidationError as error:
        raise ScenarioError("; ".join(_describe(e) for e in error.errors())) from None
    sweep.base  # the scenario and its overrides must be valid
    return sweep


def _describe(error: Mapping[str, Any]) -> str:
    loc = [str(p) for p in error["loc"] if p not in ("uniform", "normal", "lognormal")]
    key = ".".join(loc)
    if error["type"] == "value_error":
        return str(error["ctx"]["error"])
    if error["type"] == "extra_forbidden":
        return f"{key}: unknown key"
    if error["type"] == "missing":
        return f"{key}: missing (a required key here)"
    return f"{key} = {error['input']!r}: {error['msg']}"


def _run_chunk(sweep: Sweep, runs: list[int]) -> tuple[list[dict[str, Any]], Any]:
    """A chunk's rows (each run's parameters, its status and the kept metrics; None
    where the run is invalid, with the message) and, with kept traces, their Arrow table
    (one row per valid run: ``run``, then ``t`` and each name as lists), else None. The
    valid runs go to the batch core together (:func:`ehsa.simulation.simulate_many`)."""
    from .simulation import simulate_many

    rows, valid = [], []
    for run in runs:
        parameters = sweep.parameters_of(run)
        row = {"run": run, "seed": sweep.spec.seed, **parameters}
        try:
            valid.append((row, sweep.base.updated(parameters)))
            row.update(status="ok", message="")
        except ScenarioError as error:
            row.update(status="invalid", message=str(error), **dict.fromkeys(sweep.metrics))
        rows.append(row)
    kept = sweep.spec.traces
    names, every = (kept.names, kept.every) if kept else ([], 1)
    results = simulate_many([scenario for _, scenario in valid], names, every)
    for (row, _), result in zip(valid, results):
        row.update({name: result.metrics.get(name) for name in sweep.metrics})
    traces = _trace_table([row["run"] for row, _ in valid], results, ["t", *names]) if kept else None
    return rows, traces


def _trace_table(runs: list[int], results: list, names: list[str]):
    """One row per run: ``run`` and each trace the runs have, as a list column."""
    import pyarrow as pa

    columns = {"run": pa.array(runs, pa.int64())}
    for name in names:
        if all(name in result.channels for result in results):
            arrays = [result.channels[name] for result in results]
            offsets = np.cumsum([0, *(a.size for a in arrays)], dtype=np.int64)
            values = np.concatenate(arrays) if arrays else np.empty(0)
            columns[name] = pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(values, pa.float64()))
    return pa.table(columns)


def _one_thread() -> None:
    """Worker processes share the cores: one numba thread each."""
    import numba

    numba.set_num_threads(1)


def _run_task(sweep: Sweep, runs: list[int]) -> tuple[list[dict[str, Any]], Any]:
    """A chunk as a Dask task: the cluster's threads share the cores, so the batch core
    runs on this one alone (numba's thread count is per calling thread)."""
    _one_thread()
    return _run_chunk(sweep, runs)


def _part_path(folder: Path, first: int, kind: str = "parts") -> Path:
    return folder / kind / f"part-{first:09d}.arrow"


def _parts(out: Path) -> list[Path]:
    return sorted((out / "parts").glob("part-*.arrow"))


def _write_part(path: Path, table) -> None:
    """A chunk's table as an Arrow IPC file: several times cheaper to write and read
    back than Parquet, which only the compacted tables need."""
    import pyarrow.feather as feather

    write_atomically(path, lambda tmp: feather.write_feather(table, tmp, compression="uncompressed"))


def finished_runs(out: Path) -> set[int]:
    """Run ids already written in ``out``'s part files."""
    import pyarrow.feather as feather

    done = set()
    for part in _parts(out):
        done.update(feather.read_table(part, columns=["run"]).column("run").to_pylist())
    return done


#: Runs per chunk at most by default: enough for the batch core's threads and for a part
#: file to cost little beside its runs (a run of 6·10⁴ steps takes about 2 ms).
DEFAULT_CHUNK = 256
#: Chunks per worker at least by default, so that workers finishing early find more.
CHUNKS_PER_WORKER = 4
#: The kept traces a default chunk holds at most in memory [bytes].
TRACE_CHUNK_BYTES = 256 * 2**20


def run_sweep(sweep: Sweep, out: str | Path, workers: int = 1, resume: bool = False,
              chunk: int | None = None, progress: Callable[[int], None] | None = None,
              scheduler: str | None = None) -> Path:
    """Run every (missing) run of ``sweep`` into ``out``; return ``out/runs.parquet``.

    Chunks of ``chunk`` runs go to this process (``workers = 1``: the batch core's
    threads), to ``workers`` local processes, or to the Dask cluster whose scheduler
    listens at ``scheduler`` (``tcp://host:port``); either way each finished chunk is
    written as it arrives and ``progress`` is called with its size. By default a chunk
    is :data:`DEFAULT_CHUNK` runs, fewer where that would leave a worker (process or
    Dask thread) fewer than :data:`CHUNKS_PER_WORKER` chunks, or hold more kept traces
    than :data:`TRACE_CHUNK_BYTES`.
    """
    if chunk is not None and chunk < 1:
        raise ScenarioError(f"--chunk = {chunk}: must be ≥ 1 (runs per chunk)")
    out = Path(out)
    if (out / "parts").exists() and not resume and any((out / "parts").iterdir()):
        raise ScenarioError(f"--out {str(out)!r}: holds a sweep already; pass --resume to complete it")
    if resume:  # a killed sweep may leave a part it was writing: never a part file
        for folder in (out / "parts", out / "trace-parts"):
            for unfinished in folder.glob(".part-*.tmp"):
                unfinished.unlink()
    done = finished_runs(out) if resume else set()
    pending = [r for r in range(sweep.runs) if r not in done]
    import pyarrow as pa

    for rows, traces in _chunk_results(sweep, pending, chunk, workers, scheduler):
        first = rows[0]["run"]
        if traces is not None:  # before the rows: a finished chunk has its traces
            _write_part(_part_path(out, first, "trace-parts"), traces)
        _write_part(_part_path(out, first), pa.Table.from_pylist(rows))
        if progress:
            progress(len(rows))
    return compact(out)


def _chunks(pending: list[int], chunk: int | None, workers: int,
            largest: int = DEFAULT_CHUNK) -> list[list[int]]:
    """``pending`` (ascending) in chunks of ``chunk`` runs, or by default of at most
    ``largest``, fewer to give each of ``workers`` several; a chunk never spans a gap
    (finished runs), so that every part file holds a range of runs and the parts in
    order hold the runs in order."""
    if chunk is None:
        balanced = len(pending) // (CHUNKS_PER_WORKER * workers) if workers > 1 else largest
        chunk = max(min(largest, balanced), 1)
    gaps = [i for i in range(1, len(pending)) if pending[i] != pending[i - 1] + 1]
    ranges = [pending[a:b] for a, b in zip([0, *gaps], [*gaps, len(pending)])]
    return [r[i:i + chunk] for r in ranges for i in range(0, len(r), chunk)]


def _chunk_results(sweep: Sweep, pending: list[int], chunk: int | None, workers: int,
                   scheduler: str | None) -> Iterable[tuple[list[dict[str, Any]], Any]]:
    """The rows and traces of each chunk, as they finish."""
    largest = sweep.largest_chunk
    if scheduler:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise ScenarioError("--scheduler: needs dask.distributed (pip install 'ehsa[cluster]')") from None
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as error:
            raise ScenarioError(f"--scheduler = {scheduler!r}: no Dask scheduler answers ({error})") from None
        with client:
            chunks = _chunks(pending, chunk, max(sum(client.nthreads().values()), 1), largest)
            shared = client.scatter(sweep, broadcast=True)
            futures = client.map(_run_task, [shared] * len(chunks), chunks, pure=False)
            for future in as_completed(futures):
                yield future.result()
    elif workers <= 1:
        yield from (_run_chunk(sweep, c) for c in _chunks(pending, chunk, 1, largest))
    else:
        # spawned, not forked: a fork would copy numba's running thread pool
        spawn = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=spawn, initializer=_one_thread) as pool:
            yield from pool.map(_run_chunk, itertools.repeat(sweep), _chunks(pending, chunk, workers, largest))


def compact(out: Path) -> Path:
    """Gather the part files into ``runs.parquet``, sorted by run, and the trace parts
    of finished chunks into ``traces.parquet``, one row group per chunk (each file
    whole or not at all)."""
    import pyarrow as pa
    import pyarrow.feather as feather
    import pyarrow.parquet as pq

    parts = _parts(out)
    table = pa.concat_tables([feather.read_table(p) for p in parts], promote_options="default")
    path = out / "runs.parquet"
    write_atomically(path, lambda tmp: pq.write_table(table.sort_by("run"), tmp))
    traced = [t for t in (out / "trace-parts" / p.name for p in parts) if t.exists()]
    if traced:
        write_atomically(out / "traces.parquet", lambda tmp: _concatenate(traced, tmp))
    return path


def _concatenate(parts: list[Path], path: Path) -> None:
    """Stream the Arrow IPC ``parts`` into one Parquet file, a part at a time."""
    import pyarrow.feather as feather
    import pyarrow.parquet as pq

    schema = feather.read_table(parts[0]).schema  # floats: dictionaries would only cost time
    with pq.ParquetWriter(path, schema, use_dictionary=False) as writer:
        for part in parts:
            writer.write_table(feather.read_table(part, memory_map=True))


def read_traces(out: str | Path, runs: Iterable[int] | None = None) -> dict[int, dict[str, np.ndarray]]:
    """The kept traces of a finished sweep in ``out``: ``{run: {"t": …, name: …}}``, for
    every successful run or only ``runs``."""
    import pyarrow.parquet as pq

    path = Path(out) / "traces.parquet"
    if not path.is_file():
        raise ScenarioError(f"{str(path)!r} does not exist (a sweep file with traces = {{names = […]}} "
                            "keeps them)")
    filters = None if runs is None else [("run", "in", list(runs))]
    table = pq.read_table(path, filters=filters)
    names = [n for n in table.column_names if n != "run"]
    columns = {n: table.column(n).combine_chunks() for n in names}
    return {run: {n: columns[n][i].values.to_numpy() for n in names}
            for i, run in enumerate(table.column("run").to_pylist())}


@dataclass(frozen=True)
class SweepTable:
    """A finished sweep's rows as columns: the swept parameters, the metrics, the status."""

    columns: dict[str, np.ndarray]
    parameters: list[str]
    metrics: list[str]

    @classmethod
    def read(cls, folder: str | Path) -> "SweepTable":
        import pyarrow.parquet as pq

        path = Path(folder) / "runs.parquet"
        if not path.is_file():
            raise ScenarioError(f"sweep-report: {str(path)!r} does not exist (run ehsa sweep first)")
        table = pq.read_table(path)
        names = table.column_names
        fixed = {"run", "seed", "status", "message"}
        metrics = [n for n in names if n in METRICS]
        parameters = [n for n in names if n not in fixed and n not in METRICS]
        columns = {n: np.array(table.column(n).to_pylist(), dtype=object) for n in names}
        return cls(columns, parameters, metrics)

    @property
    def ok(self) -> np.ndarray:
        return self.columns["status"] == "ok"

    def numeric(self, name: str, every_run: bool = False) -> np.ndarray:
        """Column ``name`` over the ok runs (or every run) as floats (NaN where a metric
        is None: the run has no such value, or is invalid)."""
        values = self.columns[name] if every_run else self.columns[name][self.ok]
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    def is_numeric(self, name: str) -> bool:
        return all(isinstance(v, (int, float)) or v is None for v in self.columns[name])
