"""Several records of one unit fitted together: the model's parameters shared, each
record's sensor offsets its own.

A fit file whose ``measurement`` is a list (``["step.csv", "sine.csv"]``) reads each
record with the same ``[columns]``, drives the model with each record's ``[inputs]`` and
compares its ``[outputs]``: the cost is the sum of the records' χ²,
``Σ_records Σ_outputs Σ_samples ((model + offset − measured)/σ)²``. Every parameter of
``[parameters]`` is shared but a sensor's offset ``offsets.CHANNEL``, fitted once per
record as ``offsets.CHANNEL@k`` (``k`` the record's place in the list, from 1): a sensor
zeroed again between two tests reads each with its own offset. The inputs' delay, a
property of the bench's acquisition, is shared. The records' information adds (``JᵀJ``
is the sum of theirs): a parameter two records inform has a narrower interval than
either gives, and one that a single record excites is identifiable from the pair. A
candidate's runs of every record are one batch-core call and one evaluation of
``optimizer.max_evaluations``.
"""

import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..measurement import Measurement, Measurements
from ..records import Record, on_record, root_mean_square
from ..result import Result
from ..scenario import Scenario
from .fitfile import RECORD_MARK, Fit, load_fit
from .objective import BudgetSpent, Objective, simulated


# ------------------------------------------------------------- the records
def records_of(fit: Fit, measurement) -> tuple[Fit, Measurement]:
    """What ``fit`` compares: ``measurement`` (a :class:`Measurement`, a file, or a list
    of them, in place of the fit file's records) or else the fit file's records (several:
    one ``Measurements``); and the fit, made again for as many records where they
    are not as many as its file lists. Refuses a record given twice and a record without
    an output."""
    if measurement is None:
        found = fit.read()
    elif isinstance(measurement, Measurement):
        found = measurement
    elif isinstance(measurement, (str, Path)):
        found = fit.read(measurement)
    else:
        given = [m if isinstance(m, Measurement) else fit.read(m) for m in measurement]
        if not given:
            raise ScenarioError("measurement = []: name a record, or a list of records of one unit")
        found = given[0] if len(given) == 1 else Measurements.of(given)
    parts = _parts(found)
    for k, part in enumerate(parts):
        for other in parts[:k]:
            if part.digest == other.digest:
                raise ScenarioError(
                    f"measurement: {part.path!r} is the same record as {other.path!r} (equal content); "
                    "list each record once"
                )
    if len(parts) != fit.record_count:
        fit = load_fit(fit, {"measurement": [part.path for part in parts]}, type(fit.spec))
    found.require(list(fit.spec.outputs), "comparing the outputs")
    return fit, found


def _parts(measurement: Measurement) -> tuple[Measurement, ...]:
    return measurement.parts if isinstance(measurement, Measurements) else (measurement,)


def parts_of(objective: Objective) -> list[Objective]:
    """Each record's objective: the joint one's ``parts``, or the one itself."""
    return objective.parts if isinstance(objective, JointObjective) else [objective]


def objective_on(
    fit: Fit, measurement: Measurement, budget: int, kept: np.ndarray | None = None
) -> Objective:
    """The objective of ``fit`` on ``measurement``: the record's (compared at its samples
    ``kept``, default all), or the records' together (:class:`JointObjective`) where it
    holds several."""
    inputs = fit.spec.inputs
    records = [
        on_record(fit.base, part, inputs.command, inputs.load, inputs.hold, inputs.delay)
        for part in _parts(measurement)
    ]
    if len(records) == 1:
        return Objective(records[0], fit.keys, dict(fit.spec.outputs), budget, kept)
    return joined(records, fit.keys, dict(fit.spec.outputs), budget)


def joined(
    records: Sequence[Record], keys: list[str], sigma: dict[str, float], budget: int
) -> "JointObjective":
    """The joint objective of ``records`` over the parameters ``keys`` (each record's
    offsets marked ``@k``): each record's objective over the shared ones and its own."""
    parts = [
        Objective(record, [key.partition(RECORD_MARK)[0] for key in part_keys(keys, k)], sigma, budget)
        for k, record in enumerate(records)
    ]
    return JointObjective(records[0], keys, sigma, budget, parts=parts)


def horizon_stages(objective: Objective, leading: Sequence[Sequence[Record]]) -> list[Objective]:
    """The growing horizon's objectives, shortest first, from each record's leading parts
    ``leading`` (shortest first): a record with fewer parts than another (fewer samples)
    is fitted over its shortest part in the stages before its own."""
    if not isinstance(objective, JointObjective):
        return [
            Objective(
                part, objective.keys, objective.sigma, objective.budget, objective.kept[: part.times.size]
            )
            for part in leading[0]
        ]
    depth = max(map(len, leading))
    stages = []
    for i in range(depth):
        records = [
            parts[max(i - depth + len(parts), 0)] if parts else whole.record
            for parts, whole in zip(leading, objective.parts)
        ]
        stages.append(joined(records, objective.keys, objective.sigma, objective.budget))
    return stages


# ------------------------------------------------------------ the objective
@dataclass(eq=False)
class JointObjective(Objective):
    """The σ-weighted residuals of candidates over several records, end to end: a
    candidate is a vector of ``keys`` (the shared parameters and each record's own,
    ``offsets.CHANNEL@k``), each record's objective in ``parts`` (its ``record``: the
    first's) sees the shared ones and its own; a candidate's runs of every record are
    one batch-core call with the other candidates' and count as one evaluation."""

    parts: list[Objective] = field(default_factory=list)
    columns: list[np.ndarray] = field(init=False)

    def __post_init__(self):
        self.limit = self.budget
        self.measured = np.concatenate([part.measured for part in self.parts])
        self.columns = [
            np.array([self.keys.index(key) for key in part_keys(self.keys, k)], int)
            for k in range(len(self.parts))
        ]

    def at_half_step(self) -> "JointObjective":
        """Every record's objective at half the model's step (the intervals' step check)."""
        parts = [part.at_half_step() for part in self.parts]
        return JointObjective(parts[0].record, self.keys, self.sigma, sys.maxsize, parts=parts)

    def scenario(self, x: Sequence[float]) -> Scenario:
        """The model of the first record with the parameter values ``x``."""
        return self.parts[0].scenario(np.asarray(x, float)[self.columns[0]])

    def results(self, X: np.ndarray) -> list:
        """Per row of ``X``, its run of each record (a tuple), or the ``ScenarioError``
        of a run that cannot be made; :class:`BudgetSpent` beyond the limit."""
        if self.evaluations + len(X) > self.limit:
            raise BudgetSpent
        X = np.asarray(X, float)
        scenarios = [part.scenario_or_error(x[c]) for x in X for part, c in zip(self.parts, self.columns)]
        runs = simulated(scenarios, list(self.sigma))
        self.evaluations += len(X)
        n = len(self.parts)
        rows = [runs[k * n : (k + 1) * n] for k in range(len(X))]
        return [next((r for r in row if isinstance(r, ScenarioError)), tuple(row)) for row in rows]

    def sampled(self, result: tuple[Result, ...]) -> dict[str, np.ndarray]:
        """The compared outputs of each record's run at its measured times, end to end."""
        each = [part.sampled(run) for part, run in zip(self.parts, result)]
        return {name: np.concatenate([s[name] for s in each]) for name in self.sigma}

    def weighted(self, result: tuple[Result, ...], x: Sequence[float] | None = None) -> np.ndarray:
        """Each record's :meth:`Objective.weighted`, end to end."""
        return np.concatenate(
            [
                part.weighted(run, None if x is None else np.asarray(x, float)[c])
                for part, c, run in zip(self.parts, self.columns, result)
            ]
        )

    def by_output(self, r: np.ndarray) -> Iterator[tuple[str, np.ndarray]]:
        """Each output's name and its parts of the residuals ``r``, every record's end to end."""
        pieces: dict[str, list] = {name: [] for name in self.sigma}
        begin = 0
        for part in self.parts:
            for name, piece in part.by_output(r[begin : begin + part.points]):
                pieces[name].append(piece)
            begin += part.points
        for name, piece in pieces.items():
            yield name, np.concatenate(piece)


def part_keys(keys: list[str], record: int) -> list[str]:
    """The parameters among ``keys`` that the record ``record`` (from 0) sees."""
    return [key for key in keys if RECORD_MARK not in key or key.endswith(f"{RECORD_MARK}{record + 1}")]


# ------------------------------------------------------------- the results
@dataclass(frozen=True, eq=False)
class RecordFit:
    """One record of a fit: the ``record``, its fitted run and the start's, its sensors'
    fitted and starting offsets [SI] by output, its points and RMS error per output [SI]
    (over the samples fitted: a held-out window's are not)."""

    record: Record
    result: Result
    start_result: Result | None
    offsets: dict[str, float]
    start_offsets: dict[str, float]
    rms: dict[str, float]

    @property
    def points(self) -> int:
        return self.record.measurement.t.size * len(self.rms)

    def output(self, name: str, start: bool = False) -> np.ndarray:
        """The output ``name`` as the record's sensor reads it at the measured times: the
        fitted run plus the sensor's fitted offset (``start``: the start's)."""
        run, offsets = (self.start_result, self.start_offsets) if start else (self.result, self.offsets)
        return self.record.sampled(run, [name])[name] + offsets[name]


def record_fits(
    objective: Objective, fitted, started, x: np.ndarray, start: np.ndarray
) -> tuple[RecordFit, ...]:
    """Each record's :class:`RecordFit` from the runs ``fitted`` at ``x`` and ``started``
    at ``start`` (a ``ScenarioError`` where the start cannot be run)."""
    joint = isinstance(objective, JointObjective)
    parts = parts_of(objective)
    columns = objective.columns if joint else [np.arange(len(x))]
    runs = fitted if joint else (fitted,)
    starts = (None,) * len(parts) if isinstance(started, ScenarioError) else started if joint else (started,)
    found = []
    for part, c, run, begun in zip(parts, columns, runs, starts):
        offsets = part.offsets(x[c])
        model = part.sampled(run)
        measured = part.record.measurement
        rms = {
            name: root_mean_square((model[name] + offsets[name] - measured[name])[part.kept])
            for name in part.sigma
        }
        found.append(RecordFit(part.record, run, begun, offsets, part.offsets(start[c]), rms))
    return tuple(found)


def pooled_rms(fits: Sequence[RecordFit]) -> dict[str, float]:
    """The RMS error per output [SI] over every record's samples."""
    sizes = [fit.record.measurement.t.size for fit in fits]
    return {
        name: math.sqrt(sum(n * fit.rms[name] ** 2 for n, fit in zip(sizes, fits)) / sum(sizes))
        for name in fits[0].rms
    }
