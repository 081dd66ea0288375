"""Parameter sweeps and Monte Carlo runs of a scenario.

A sweep file (TOML) names a ``scenario`` (preset or path), a ``seed`` (needed by
random parameters), the number of ``samples``, the ``metrics`` to keep (default: all of
the scenario kind's), an ``[overrides]`` table of dotted keys for every run and a
``[parameters]`` table keyed by dotted key, each either a list (a grid axis; several
lists make the full-factorial grid, crossed with the samples) or a distribution::

    "friction.static_force" = [1800.0, 2000.0, 2200.0]
    "servovalve.flow_gain" = {distribution = "normal", mean = 0.2, std = 0.01, bounds = [0.15, 0.25]}
    "friction.dynamic_force" = {distribution = "lognormal", median = 1400.0, sigma = 0.1}
    "load.amplitude" = {distribution = "uniform", low = 6000.0, high = 10000.0}

Run ``r`` is grid point ``r // samples``, sample ``r % samples``; its random numbers come
from ``numpy.random.default_rng([seed, r])``, so a run is reproducible alone and does not
depend on how the runs are chunked. Bounds truncate a distribution exactly (inverse
CDF of a uniform draw between the bounds' CDF values).

Results: ``DIR/runs.parquet``, one row per run (``run``, ``seed``, ``status``,
``message``, every swept parameter by its dotted key, every kept metric; the column
types are decided once from the resolved sweep); with ``traces = {names = ["xj", ...],
every = k}``, each successful run's traces (every k-th output row and the last step) in
``DIR/traces.parquet``: one row per run, ``run`` and ``t`` and each name as a list column
(:func:`ehsa.read_traces`). A run that cannot be made (a step above the stability limit, no
trim, a state that becomes non-finite) is a row with status ``invalid`` and its message.

The folder belongs to its sweep: ``DIR/sweep.json`` records the resolved sweep (the
base scenario with its tables' data, the parameters, metrics and traces) and ehsa's
version, and a resume with anything else is refused; while a sweep writes, ``DIR/.lock``
keeps any other out. Chunks of runs are written as Arrow IPC part files under
``DIR/parts/`` and ``DIR/trace-parts/`` (each whole or not at all) and compacted at the
end, a part at a time, so an interrupted sweep keeps every finished chunk and ``resume``
runs only the missing ones. Chunks run in local processes or on an existing Dask
cluster, with the same table either way (:mod:`ehsa.jobs` keeps the folder).
"""

import json
import math
import tomllib
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator
from scipy.special import ndtr, ndtri  # the standard normal's CDF and its inverse

from ._memory import require_memory
from ._table import Table, clause
from .errors import ScenarioError, StabilityWarning
from .jobs import (
    CLUSTER_TIMEOUT,
    DEFAULT_CHUNK,
    TRACE_CHUNK_BYTES,
    run_job,
)
from .metrics import INTEGER_METRICS, KIND_METRICS, METRICS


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

    def _clipped(self, x: float) -> float:
        return min(max((x - self.low) / (self.high - self.low), 0.0), 1.0)

    def probability(self, low: float, high: float) -> float:
        return self._clipped(high) - self._clipped(low)

    def draw(self, u: float) -> float:
        low, high = self.bounds or (self.low, self.high)
        a, b = self._clipped(low), self._clipped(high)
        return self.low + (self.high - self.low) * (a + (b - a) * u)


def _normal_between(za: float, zb: float, u: float) -> float:
    """The standard normal truncated to ``[za, zb]`` at the quantile ``u`` of that
    interval, by its inverse CDF; an interval in the upper tail is mirrored into the
    lower one, where ``Φ`` keeps its digits (Φ → 1 would lose them)."""
    if za >= 0:
        return -ndtri(ndtr(-zb) + (1 - u) * (ndtr(-za) - ndtr(-zb)))
    return ndtri(ndtr(za) + u * (ndtr(zb) - ndtr(za)))


def _normal_mass(za: float, zb: float) -> float:
    """``Φ(zb) − Φ(za)``, computed in the tail where it is precise."""
    return ndtr(-za) - ndtr(-zb) if za >= 0 else ndtr(zb) - ndtr(za)


class Normal(_Law):
    distribution: Literal["normal"]
    mean: float
    std: float = Field(gt=0)

    def _z(self, x: float) -> float:
        return (x - self.mean) / self.std

    def probability(self, low: float, high: float) -> float:
        return _normal_mass(self._z(low), self._z(high))

    def draw(self, u: float) -> float:
        low, high = self.bounds or (-math.inf, math.inf)
        return self.mean + self.std * _normal_between(self._z(low), self._z(high), u)


class LogNormal(_Law):
    """By its median and the standard deviation ``sigma`` of its logarithm."""

    distribution: Literal["lognormal"]
    median: float = Field(gt=0)
    sigma: float = Field(gt=0)

    def _z(self, x: float) -> float:
        return math.log(x / self.median) / self.sigma if x > 0 else -math.inf

    def probability(self, low: float, high: float) -> float:
        return _normal_mass(self._z(low), self._z(high))

    def draw(self, u: float) -> float:
        low, high = self.bounds or (0.0, math.inf)
        return self.median * math.exp(self.sigma * _normal_between(self._z(low), self._z(high), u))


DISTRIBUTIONS = {"uniform": Uniform, "normal": Normal, "lognormal": LogNormal}
Distribution = Annotated[Uniform | Normal | LogNormal, Field(discriminator="distribution")]


class KeptTraces(Table):
    """Which traces to keep per run, and every how many output rows."""

    names: list[str] = Field(min_length=1)
    every: int = Field(default=1, ge=1)


class SweepFile(Table):
    """The sweep file's contract (see the module)."""

    scenario: str
    seed: int | None = Field(default=None, ge=0, lt=2**63)
    samples: int = Field(default=1, ge=1)
    metrics: list[str] | None = None
    traces: KeptTraces | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    parameters: dict[str, list[Any] | Distribution] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _tables_of_overrides(cls, data):
        """``[overrides.solver]`` tables (and ``solver = {dt = …}``) as dotted keys."""
        from .scenario.keys import dotted_tables

        if isinstance(data, dict) and isinstance(data.get("overrides"), dict):
            data = {**data, "overrides": dotted_tables(data["overrides"])}
        return data

    @model_validator(mode="after")
    def _consistent(self):
        if self.metrics == []:
            raise ValueError("metrics = []: keeps no metric; leave the key out to keep them all")
        for name in self.metrics or []:
            if name not in METRICS:
                raise ValueError(f"metrics: {name!r} is not a metric (allowed: {', '.join(METRICS)})")
        random = [key for key, value in self.parameters.items() if not isinstance(value, list)]
        if random and self.seed is None:
            raise ValueError(f"seed: missing (a required key with random parameters: {', '.join(random)})")
        for key, value in self.parameters.items():
            if isinstance(value, list) and not value:
                raise ValueError(f"parameters.{key}: a grid axis needs at least one value")
            if not isinstance(value, list) and value.bounds is not None:
                low, high = value.bounds
                if not low < high or not value.probability(low, high) > 0:
                    raise ValueError(
                        f"parameters.{key}.bounds = {list(value.bounds)}: must be "
                        "increasing and hold some probability"
                    )
            if key in self.overrides:
                raise ValueError(f"parameters.{key}: also in [overrides]; give it in one place")
        return self


#: The file of a sweep's folder that records the sweep.
MANIFEST = "sweep.json"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its file's contract and where relative paths start (a
    :class:`ehsa.jobs.Job`)."""

    spec: SweepFile
    folder: Path

    noun = "sweep"
    manifest_name = MANIFEST
    table_name = "runs.parquet"
    fewer_runs = "lower samples or the grid, or keep fewer traces"

    @property
    def keeps_traces(self) -> bool:
        return self.spec.traces is not None

    def run_chunk(self, runs: range) -> tuple[list[dict[str, Any]], Any]:
        return _run_chunk(self, runs)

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

    @cached_property
    def metrics(self) -> list[str]:
        """The metrics kept: the file's, or every metric of the scenario's kind."""
        return self.spec.metrics or list(KIND_METRICS[self.base.kind])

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
                values[key] = float(law.draw(rng.random()))
        return values

    @cached_property
    def base(self):
        """The scenario with the overrides, validated once per process."""
        from .scenario import load_scenario

        return load_scenario(self.scenario_source(), self.spec.overrides)

    @cached_property
    def column_types(self) -> dict[str, str]:
        """Each column of the run table and its Arrow type, decided from the resolved
        sweep: a grid axis of booleans is ``bool``, of whole numbers ``int64``, of
        numbers ``float64``, of anything else (words, or words and numbers) ``string``
        (the values as written); a distribution ``float64``; a metric by its kind."""
        types = {"run": "int64", "seed": "int64", "status": "string", "message": "string"}
        for key, axis in self.grid_axes.items():
            types[key] = _axis_type(axis)
        types.update(dict.fromkeys(self.distributions, "float64"))
        types.update({m: "int64" if m in INTEGER_METRICS else "float64" for m in self.metrics})
        return types

    @cached_property
    def schema(self):
        """The run table's Arrow schema (:attr:`column_types`)."""
        import pyarrow as pa

        return pa.schema([(name, getattr(pa, kind)()) for name, kind in self.column_types.items()])

    @property
    def largest_chunk(self) -> int:
        """The most runs a default chunk holds: :data:`ehsa.jobs.DEFAULT_CHUNK`, fewer where
        their kept traces (as long as the base scenario's) exceed
        :data:`ehsa.jobs.TRACE_CHUNK_BYTES`."""
        kept = self.spec.traces
        if not kept:
            return DEFAULT_CHUNK
        return max(min(DEFAULT_CHUNK, TRACE_CHUNK_BYTES // self.trace_bytes_per_run()), 1)

    def trace_bytes_per_run(self) -> int:
        from .simulation import trace_steps_count

        solver = self.base.solver
        rows = trace_steps_count(
            solver.steps, min(solver.output_every * self.spec.traces.every, solver.steps)
        )
        return 8 * rows * (len(self.spec.traces.names) + 1)

    def scenario_source(self) -> str:
        from .scenario import presets

        source = self.spec.scenario
        path = Path(source)
        if source in presets() or path.is_absolute():
            return source
        beside = self.folder / path  # a file relative to the sweep file's folder
        return str(beside) if beside.exists() or source.endswith(".toml") else source

    def resolved(self) -> dict[str, Any]:
        """What the sweep is, all of it: the base scenario resolved (a table signal's
        data by its digest), the parameters, metrics, traces, seed and samples. Two
        sweeps whose resolved forms differ cannot share a folder."""
        base = self.base
        tables = [
            name
            for name in ("command", "load", "force")  # tabulated: their data
            if name in type(base).model_fields and getattr(base, name).kind == "table"
        ]
        return {
            "scenario": self.spec.scenario,
            "base": base.to_dict(),
            "signals": {name: getattr(base, name).content_key for name in tables},
            "seed": self.spec.seed,
            "samples": self.spec.samples,
            "metrics": self.metrics,
            "traces": self.spec.traces.model_dump() if self.spec.traces else None,
            "overrides": self.spec.overrides,
            "axes": list(self.spec.parameters),  # their order numbers the runs
            "parameters": {
                k: v if isinstance(v, list) else v.model_dump() for k, v in self.spec.parameters.items()
            },
        }

    def check(self) -> None:
        """The checks that need the base scenario: each parameter key exists in it,
        each kept trace and metric belongs to its kind."""
        from .scenario import check_key

        base = self.base
        for key in self.spec.parameters:
            shapes = self.grid_axes.get(f"{key.partition('.')[0]}.kind", [])
            check_key(base, key, f"parameters.{key}", shapes)
        allowed = set(KIND_METRICS[base.kind])
        for name in self.spec.metrics or []:
            if name not in allowed:
                raise ScenarioError(
                    f"metrics: {name!r} is not a metric of a {base.kind!r} scenario "
                    f"(allowed: {', '.join(KIND_METRICS[base.kind])})"
                )
        if self.spec.traces:
            self._check_traces(base)

    def _check_traces(self, base) -> None:
        from .core.stepping import MECHANISM_CHANNELS
        from .simulation import servo_channels

        channels = servo_channels(base) if base.servo else MECHANISM_CHANNELS
        for name in self.spec.traces.names:
            if name not in channels:
                raise ScenarioError(
                    f"traces.names: {name!r} is not a trace of this sweep's runs "
                    f"(allowed: {', '.join(channels)}; t comes with them)"
                )
        if base.servo and {"p1", "p2"} & set(self.spec.traces.names) and "actuator.fluid" in self.grid_axes:
            raise ScenarioError(
                "traces.names: p1 and p2 exist only for compressible runs, and the "
                "sweep varies actuator.fluid"
            )


def _axis_type(axis: list) -> str:
    numbers = [v for v in axis if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if all(isinstance(v, bool) for v in axis):
        return "bool_"
    if len(numbers) < len(axis) or any(isinstance(v, int) and not -(2**63) <= v < 2**63 for v in numbers):
        return "string"  # words, or whole numbers too long for int64: as written
    return "int64" if all(isinstance(v, int) for v in numbers) else "float64"


def _cell(value: Any, kind: str) -> Any:
    """A parameter's value as its column holds it (words as written, the rest as JSON)."""
    if kind == "float64":
        return float(value)
    if kind != "string" or isinstance(value, str):
        return value
    return json.dumps(value, default=str)  # a TOML date as its text


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (see the module for its keys).

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file (TOML); a relative scenario path starts at its folder.

    Returns
    -------
    Sweep
        Its runs (:meth:`Sweep.parameters_of`), base scenario and table schema.

    Raises
    ------
    ScenarioError
        Naming the key, the value and what is allowed; parameter keys, traces and
        metrics checked against the scenario before any run.
    """
    if not isinstance(path, (str, Path)):
        raise TypeError(f"load_sweep(path): expected a sweep file path, got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep {str(path)!r}: no such file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, RecursionError) as error:
        why = "nested too deeply" if isinstance(error, RecursionError) else error
        raise ScenarioError(f"sweep {str(path)!r}: not valid TOML ({why})") from None
    try:
        sweep = Sweep(SweepFile.model_validate(data), path.resolve().parent)
    except ValidationError as error:
        raise ScenarioError(_describe(error.errors(), data)) from None
    sweep.check()
    return sweep


def _describe(errors: list, data: Mapping[str, Any]) -> str:
    """One clause per problem, in the sweep file's words (never pydantic's names for
    its alternatives), each once."""
    clauses = []
    for error in errors:
        text = _clause_of(error, data)
        if text and text not in clauses:
            clauses.append(text)
    return "; ".join(clauses)


def _clause_of(error: Mapping[str, Any], data: Mapping[str, Any]) -> str | None:
    loc = [str(p) for p in error["loc"]]
    if loc[:1] != ["parameters"] or len(loc) < 3:
        return str(error["ctx"]["error"]) if error["type"] == "value_error" else clause(".".join(loc), error)
    key = loc[1]
    value = data.get("parameters", {}).get(key)
    if "." not in key:
        return (
            f"parameters.{key}: not a dotted scenario key (a key written after [parameters] "
            "belongs to that table: put the sweep's own keys before it)"
        )
    if isinstance(value, list) or not isinstance(value, Mapping):
        if isinstance(value, list):
            return None if error["type"] != "list_type" else clause(f"parameters.{key}", error)
        return (
            f"parameters.{key} = {value!r}: must be a list of values (a grid axis) or a "
            'distribution table, e.g. {distribution = "normal", mean = 1.0, std = 0.1}'
        )
    if error["type"] == "list_type":  # a table: the list alternative does not apply
        return None
    kind = value.get("distribution")
    if kind not in DISTRIBUTIONS:
        return (
            f"parameters.{key}.distribution = {kind!r}: must be one of {', '.join(map(repr, DISTRIBUTIONS))}"
        )
    if error["type"] == "value_error":
        return f"parameters.{key}: {error['ctx']['error']}"
    inner = [p for p in loc[3:] if p != kind]  # past the union's and the shape's names
    return clause(".".join([f"parameters.{key}", *inner]), error)


# ------------------------------------------------------------------- running
def _run_chunk(sweep: Sweep, runs: range) -> tuple[list[dict[str, Any]], Any]:
    """A chunk's rows (each run's parameters, its status and the kept metrics; None
    where the run is invalid, with the message) and, with kept traces, their Arrow table
    (one row per valid run: ``run``, then ``t`` and each name as lists), else None. The
    valid runs go to the batch core together (:func:`ehsa.simulation.simulate_many`)."""
    from .simulation import chattering, run_failure, simulate_many

    types = sweep.column_types
    rows, valid = [], []
    for run in runs:
        parameters = sweep.parameters_of(run)
        row = {
            "run": run,
            "seed": sweep.spec.seed,
            **{key: _cell(value, types[key]) for key, value in parameters.items()},
        }
        try:
            valid.append((row, sweep.base.updated(parameters)))
        except Exception as error:  # a row, whatever the reason
            _invalid(row, error if isinstance(error, ScenarioError) else run_failure(error), sweep)
        rows.append(row)
    kept = sweep.spec.traces
    names, every = (kept.names, kept.every) if kept else ([], 1)
    with warnings.catch_warnings():  # a warning goes in its run's message, not on the console
        warnings.simplefilter("ignore", StabilityWarning)
        results = simulate_many([scenario for _, scenario in valid], names, every, errors="keep")
    done = []
    for (row, scenario), result in zip(valid, results):
        if isinstance(result, ScenarioError):
            _invalid(row, result, sweep)
            continue
        warning = chattering(scenario.effective())
        row.update(
            status="ok",
            message=f"warning: {warning}" if warning else "",
            **{name: result.metrics.get(name) for name in sweep.metrics},
        )
        done.append((row["run"], result))
    traces = _trace_table([run for run, _ in done], [r for _, r in done], ["t", *names]) if kept else None
    return rows, traces


def _invalid(row: dict, error: ScenarioError, sweep: Sweep) -> None:
    row.update(status="invalid", message=str(error), **dict.fromkeys(sweep.metrics))


def _trace_table(runs: list[int], results: list, names: list[str]):
    """One row per run: ``run`` and each trace, as a list column."""
    import pyarrow as pa

    columns = {"run": pa.array(runs, pa.int64())}
    for name in names:
        arrays = [result.channels[name] for result in results]
        offsets = np.cumsum([0, *(a.size for a in arrays)], dtype=np.int64)
        values = np.concatenate(arrays) if arrays else np.empty(0)
        columns[name] = pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(values, pa.float64()))
    return pa.table(columns)


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    workers: int = 1,
    resume: bool = False,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
    scheduler: str | None = None,
    timeout: float = CLUSTER_TIMEOUT,
) -> Path:
    """Run every (missing) run of ``sweep`` into the folder ``out``.

    Chunks of ``chunk`` runs go to this process (``workers = 1``: the batch core's
    threads), to ``workers`` local processes, or to the Dask cluster whose scheduler
    listens at ``scheduler``; either way each finished chunk is written as it arrives
    and ``progress`` is called with its size. ``out`` belongs to this sweep: a folder
    that holds another sweep, or this one without ``resume``, or that another process
    is writing, is refused (:mod:`ehsa.jobs`).

    Parameters
    ----------
    sweep : Sweep
        From :func:`load_sweep`.
    out : str or pathlib.Path
        The sweep's folder.
    workers : int, optional
        Local processes of one thread each; 1: this process, all cores.
    resume : bool, optional
        Complete the sweep already in ``out``, without recomputing a finished chunk.
    chunk : int, optional
        Runs per chunk; by default :data:`~ehsa.jobs.DEFAULT_CHUNK`, fewer to leave each
        worker :data:`~ehsa.jobs.CHUNKS_PER_WORKER` chunks or to hold at most
        :data:`~ehsa.jobs.TRACE_CHUNK_BYTES` of kept traces.
    progress : callable, optional
        Called with the size of each finished chunk.
    scheduler : str, optional
        A Dask scheduler, ``tcp://host:port``.
    timeout : float, optional
        Seconds a cluster may not answer, or have no worker, before the sweep stops
        (keeping what is done).

    Returns
    -------
    pathlib.Path
        ``out/runs.parquet`` (and, with kept traces, ``out/traces.parquet`` beside it).
    """
    if not isinstance(sweep, Sweep):
        raise TypeError(
            f"run_sweep(sweep): expected a Sweep from ehsa.load_sweep(), got {type(sweep).__name__}"
        )
    return run_job(sweep, Path(out), workers, resume, chunk, progress, scheduler, timeout)


def read_traces(out: str | Path, runs: Iterable[int] | None = None) -> dict[int, dict[str, np.ndarray]]:
    """The kept traces of a finished sweep.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep's folder (its ``traces.parquet``).
    runs : iterable of int, optional
        Only these runs (default: every successful run).

    Returns
    -------
    dict
        ``{run: {"t": …, name: …}}``, numpy arrays in SI units.
    """
    import pyarrow.parquet as pq

    path = Path(out) / "traces.parquet"
    if not path.is_file():
        raise ScenarioError(
            f"{str(path)!r} does not exist (a sweep file with traces = {{names = […]}} keeps them)"
        )
    filters = None if runs is None else [("run", "in", list(runs))]
    table = pq.read_table(path, filters=filters)
    names = [n for n in table.column_names if n != "run"]
    columns = {n: table.column(n).combine_chunks() for n in names}
    return {
        run: {n: columns[n][i].values.to_numpy() for n in names}
        for i, run in enumerate(table.column("run").to_pylist())
    }


def _kind_of(folder: Path) -> str:
    """The scenario kind a sweep folder's manifest records (``"ehsa"`` without one)."""
    try:
        return json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["sweep"]["base"]["kind"]
    except (OSError, ValueError, KeyError, TypeError):
        return "ehsa"


@dataclass(frozen=True)
class SweepTable:
    """A finished sweep's rows as columns: the swept parameters, the metrics, the status."""

    columns: dict[str, np.ndarray]
    parameters: list[str]
    metrics: list[str]
    kind: str = "ehsa"  # the scenario kind, for the parameters' units

    @classmethod
    def read(cls, folder: str | Path) -> "SweepTable":
        """The run table of the sweep folder ``folder``; ``ScenarioError`` where it is
        missing, is not a sweep's table, or would not fit in memory."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = Path(folder) / "runs.parquet"
        if not path.is_file():
            raise ScenarioError(
                f"{str(path)!r} does not exist (ehsa.run_sweep or the sweep command writes it)"
            )
        try:
            metadata = pq.read_metadata(path)
            names = metadata.schema.names
            if not {"run", "status"} <= set(names):
                raise ScenarioError(
                    f"{str(path)!r} is not a sweep's run table (it has no run and status columns)"
                )
            require_memory(
                metadata.num_rows * len(names) * 64,
                f"reading {str(path)!r}",
                "summarise it in parts (pyarrow.parquet reads a row group at a time)",
            )
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as error:
            raise ScenarioError(
                f"{str(path)!r} is not a readable Parquet file ({' '.join(str(error).split())[:120]})"
            ) from None
        fixed = {"run", "seed", "status", "message"}
        metrics = [n for n in names if n in METRICS]
        parameters = [n for n in names if n not in fixed and n not in METRICS]
        columns = {n: np.array(table.column(n).to_pylist(), dtype=object) for n in names}
        return cls(columns, parameters, metrics, _kind_of(Path(folder)))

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
