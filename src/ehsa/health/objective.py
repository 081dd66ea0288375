"""The objective of a fit: the σ-weighted residuals of candidate parameter vectors, run
through the batch core, within a budget of runs."""

import math
import sys
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ScenarioError
from ..records import Record
from ..result import Result
from ..scenario import Scenario
from .fitfile import DELAY_KEY, offset_channel

#: The cost a candidate that cannot be run is given (finite: the optimizers compare it).
FAILED_COST = 1e150


# ------------------------------------------------------------ the objective
class BudgetSpent(Exception):
    """The runs an optimizer may make are spent: it stops there."""


@dataclass(eq=False)
class Objective:
    """The σ-weighted residuals of candidates: each a vector of parameter values,
    run through the batch core with the others of its call, compared at the measured
    samples ``kept`` (default: all; a held-out window's are not); at most ``budget`` runs in
    all (``limit`` while an optimizer spends its share), the lowest cost seen and its
    candidate (``best``), and why candidates had no finite cost (runs that could not be
    made, χ² that overflows in an output)."""

    record: Record
    keys: list[str]
    sigma: dict[str, float]
    budget: int = sys.maxsize
    kept: np.ndarray | None = None
    evaluations: int = 0
    limit: int = field(init=False)
    best: tuple[float, np.ndarray | None] = (math.inf, None)
    unrunnable: int = 0
    first_error: str = ""
    overflows: Counter = field(default_factory=Counter)
    measured: np.ndarray = field(init=False)

    def __post_init__(self):
        self.limit = self.budget
        if self.kept is None:
            self.kept = np.ones(self.record.measurement.t.size, bool)
        self.measured = np.concatenate(
            [self.record.measurement[name][self.kept] / s for name, s in self.sigma.items()]
        )

    @property
    def points(self) -> int:
        return self.measured.size

    @property
    def left(self) -> int:
        """The runs that may still be made."""
        return self.limit - self.evaluations

    def absorb(self, part: "Objective") -> None:
        """Count a fit of a part of the record (a growing horizon's) as this one's: its
        runs and why they had no finite cost."""
        self.evaluations += part.evaluations
        self.unrunnable += part.unrunnable
        self.first_error = self.first_error or part.first_error
        self.overflows.update(part.overflows)

    @contextmanager
    def capped(self, runs: int, past_budget: bool = False) -> Iterator[None]:
        """At most ``runs`` more runs within the block (:class:`BudgetSpent` beyond),
        within what the budget has left, or whatever it has left with ``past_budget``
        (the intervals' own budget, after the fit's)."""
        within = self.limit if not past_budget else sys.maxsize
        saved, self.limit = self.limit, min(within, self.evaluations + runs)
        try:
            yield
        finally:
            self.limit = saved

    def at_half_step(self) -> "Objective":
        """The objective with the model stepped at half its step (the step check of the
        intervals), compared at the same samples, without a budget."""
        scenario = self.record.scenario
        record = replace(self.record, scenario=scenario.updated({"solver.dt": scenario.solver.dt / 2}))
        return Objective(record, self.keys, self.sigma, sys.maxsize, self.kept)

    def scenario(self, x: Sequence[float]) -> Scenario:
        """The model with the parameter values ``x`` (the inputs' delay moves the
        measured inputs' tables; the sensors' offsets are not the model's)."""
        values = {key: value for key, value in zip(self.keys, map(float, x)) if offset_channel(key) is None}
        delay = values.pop(DELAY_KEY, None)
        return self.record.scenario.updated(
            values if delay is None else {**values, **self.record.input_overrides(delay)}
        )

    def results(self, X: np.ndarray) -> list:
        """A run per row of ``X`` (a ``ScenarioError`` where it cannot be made), or
        :class:`BudgetSpent` if they would go beyond the limit."""
        if self.evaluations + len(X) > self.limit:
            raise BudgetSpent
        runs = simulated([self.scenario_or_error(x) for x in X], list(self.sigma))
        self.evaluations += len(X)
        return runs

    def scenario_or_error(self, x: Sequence[float]) -> Scenario | ScenarioError:
        """:meth:`scenario`, or why it cannot be made."""
        try:
            return self.scenario(x)
        except ScenarioError as error:
            return error

    def sampled(self, result: Result) -> dict[str, np.ndarray]:
        """The compared outputs of a run at the measured times."""
        return self.record.sampled(result, list(self.sigma))

    def offsets(self, x: Sequence[float]) -> dict[str, float]:
        """The sensors' offsets [SI] among the parameter values ``x``, by output."""
        found = {offset_channel(key): float(value) for key, value in zip(self.keys, x)}
        return {name: found.get(name, 0.0) for name in self.sigma}

    def weighted(self, result: Result, x: Sequence[float] | None = None) -> np.ndarray:
        """``(model + offset − measured)/σ`` of a run with the parameter values ``x``
        (their sensor offsets; none without ``x``), every output at every kept sample."""
        model = self.sampled(result)
        offsets = self.offsets(x) if x is not None else dict.fromkeys(self.sigma, 0.0)
        return (
            np.concatenate([(model[name][self.kept] + offsets[name]) / s for name, s in self.sigma.items()])
            - self.measured
        )

    def residuals(self, X: np.ndarray) -> np.ndarray:
        """:meth:`weighted` of each row of ``X``, a row each (NaN where the run cannot
        be made or its χ² reaches :data:`FAILED_COST`)."""
        R = np.full((len(X), self.points), np.nan)
        for k, result in enumerate(self.results(X)):
            if isinstance(result, ScenarioError):
                self.unrunnable += 1
                self.first_error = self.first_error or str(result)
                continue
            r = self.weighted(result, X[k])
            with np.errstate(over="ignore", invalid="ignore"):
                parts = {name: float(np.sum(part**2)) for name, part in self.by_output(r)}
            cost = sum(parts.values())
            if not cost < FAILED_COST:
                self.overflows[max(parts, key=lambda name: np.nan_to_num(parts[name], nan=math.inf))] += 1
                continue
            R[k] = r
            if cost < self.best[0]:
                self.best = (cost, np.array(X[k], float))
        return R

    def by_output(self, r: np.ndarray) -> Iterator[tuple[str, np.ndarray]]:
        """Each output's name and its part of the residuals ``r`` (of :meth:`weighted`)."""
        size = np.count_nonzero(self.kept)
        for k, name in enumerate(self.sigma):
            yield name, r[k * size : (k + 1) * size]

    def costs(self, X: np.ndarray) -> np.ndarray:
        R = self.residuals(X)
        cost = np.sum(R**2, axis=1)
        return np.where(np.isfinite(cost), cost, FAILED_COST)

    def why_unfit(self) -> str:
        """Why no candidate has had a finite cost."""
        reasons = []
        if self.unrunnable:
            reasons.append(
                f"{self.unrunnable} of the {self.evaluations} candidates could not be run "
                f"(the first: {self.first_error})"
            )
        for name, count in self.overflows.items():
            reasons.append(
                f"{count} run{'s' * (count > 1)} made, but χ² overflows (beyond {FAILED_COST:g}) in "
                f"{name}: its σ = {self.sigma[name]:g} [SI] is far below the model's errors"
            )
        return "; ".join(reasons) or "no candidate was run"


def simulated(scenarios: list, traces: list[str]) -> list:
    """A run of each of ``scenarios`` with the ``traces``, all one batch-core call (a
    ``ScenarioError`` in the list, or where its run cannot be made, in its place)."""
    import warnings

    from ..errors import StabilityWarning
    from ..simulation import simulate_many

    valid = [s for s in scenarios if not isinstance(s, ScenarioError)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        runs = iter(simulate_many(valid, traces, errors="keep"))
    return [s if isinstance(s, ScenarioError) else next(runs) for s in scenarios]
