"""Identification: the model's parameters fitted to a measured record, with honest
uncertainty, and a diagnosis from them.

A fit file (TOML) names the ``scenario`` (a preset or a file) and the ``measurement``
(relative paths start at the fit file's folder), how the file's ``[columns]`` map to
ehsa's channels, the ``[inputs]`` that drive the model (``command``, and ``load`` when
recorded: their measured channels replace the scenario's ``[command]`` and ``[load]``,
whose keys can then be neither fitted nor overridden), the ``[outputs]`` compared, each
with its noise σ [SI], the ``[parameters]`` to fit (dotted scenario keys with ``min``,
``max`` and an optional ``start``), the ``[optimizer]`` and optional ``[thresholds]``
for the diagnosis; an ``[overrides]`` table sets scenario keys for every run.

The cost is ``χ² = Σ ((model − measured)/σ)²`` over every output at every measured
time. ``method = "global"``: differential evolution over the bounds (scipy's, one
generation per batch-core call) until its population has shrunk to
:data:`GLOBAL_XTOL` of the bounds, then a local polish kept only where it lowers the
cost; ``"local"``: bounded least squares (trust-region reflective) from the start, its
Jacobian's perturbed runs one batch-core call. ``optimizer.max_evaluations`` bounds
every run of the fit: the optimizer's, the final Jacobian's and the two reported runs
(the fitted one and the start's); an optimizer that spends its share stops there, not
converged. The uncertainty is the Jacobian's at the optimum,
``C = (JᵀJ)⁻¹·max(χ²/(N − p), 1)`` (the residual variance, never below what the stated
σ imply: a fit closer than the noise is not more certain), ``N`` the points and ``p``
the parameters; the 95 % interval is ``value ± 1.96·std``.

A fit is converged only when its optimizer ended on its own criterion (the
population's spread, or least squares' tolerances), never on its budget; and not when
``χ²/N`` exceeds :data:`CHI2_LIMIT` (a model that cannot follow the record, or a false
minimum), or, for the local method, when the Jacobian jumps and the cost is lower
nearby (friction events moving by whole steps make the cost a staircase: finite
differences then stall with small, false errors). A parameter is reported as not
identifiable (never as a confident number) when the fit did not converge, when its
relative std exceeds :data:`RELATIVE_STD_LIMIT`, when its correlation with another
exceeds :data:`CORRELATION_LIMIT`, when its interval spans its bounds, or when the
outputs do not depend on it (its std is then infinite, ``null`` in ``fit.json``). Each
threshold's verdict is ``fault`` or ``healthy`` only for an identifiable parameter,
``inconclusive`` (with the reason) otherwise.
"""

import json
import math
import sys
import time
import tomllib
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator
from scipy.special import ndtr

from ._io import LOCK, locked_folder, remove_temporaries, write_all_atomically
from ._table import Table, clause
from .errors import ScenarioError
from .measurement import CHANNELS, Measurement, read_measurement
from .records import Record, on_record
from .result import Result
from .scenario import Scenario, check_key, load_scenario, presets

#: The population's spread, per parameter and as a fraction of its bounds, at which the
#: differential evolution stops.
GLOBAL_XTOL = 1e-6
#: Candidates per parameter in each generation of the differential evolution.
POPULATION_PER_PARAMETER = 8
#: A Jacobian's step, as a fraction of each parameter's bounds.
JACOBIAN_STEP = 1e-6
#: Beyond this relative difference between the forward and backward differences, a
#: Jacobian column jumps (the cost is a staircase there).
JUMP_LIMIT = 0.5
#: Where the Jacobian jumps, the local method probes the cost this far from its
#: optimum along the parameter (fractions of the bounds, both ways).
PROBE_STEPS = (1e-4, 1e-3, 1e-2, 3e-2)
#: χ²/N above this: the model does not follow the record, or the minimum is false.
CHI2_LIMIT = 2.0
#: A parameter is not identifiable above this std relative to its value (or, near 0,
#: to a hundredth of its bounds).
RELATIVE_STD_LIMIT = 0.25
#: Nor when it correlates with another above this.
CORRELATION_LIMIT = 0.99
#: The cost a candidate that cannot be run is given (finite: the optimizers compare it).
FAILED_COST = 1e150
#: Two-sided 95 % quantile of the normal distribution.
Z95 = 1.959963984540054


# ------------------------------------------------------------ the fit file
class ParameterBounds(Table):
    """An unknown: its bounds and, optionally, where the local method starts."""

    min: float = Field(description="lower bound")
    max: float = Field(description="upper bound")
    start: float | None = Field(
        default=None, description="where the local method starts (default: the scenario's value)"
    )

    @model_validator(mode="after")
    def _ordered(self):
        if not self.min < self.max:
            raise ValueError(f"min = {self.min!r}, max = {self.max!r}: min must be below max")
        if not math.isfinite(self.max - self.min):
            raise ValueError(
                f"min = {self.min!r}, max = {self.max!r}: the span max − min overflows; "
                "bound the parameter by the values it can physically take"
            )
        if self.start is not None and not self.min <= self.start <= self.max:
            raise ValueError(f"start = {self.start!r}: must lie within [{self.min!r}, {self.max!r}]")
        return self


class Threshold(Table):
    """A fault where the parameter goes above (or below) a limit."""

    above: float | None = Field(default=None, description="a fault above this limit")
    below: float | None = Field(default=None, description="a fault below this limit")

    @model_validator(mode="after")
    def _one(self):
        if (self.above is None) == (self.below is None):
            raise ValueError("give one of above = LIMIT or below = LIMIT")
        return self

    @property
    def limit(self) -> float:
        return self.above if self.above is not None else self.below


class Inputs(Table):
    """The measured channels that drive the model, how each is held between its
    samples (:data:`ehsa.records.HOLDS`: one for all, or a table by channel) and the
    delay [s] after which the model sees them (a parameter ``inputs.delay`` fits it)."""

    command: str = Field(default="com", description="the measured channel that is the command")
    load: str | None = Field(
        default=None, description="the measured channel that is the load (default: the scenario's load)"
    )
    hold: str | dict[str, str] = Field(
        default="steps",
        description="how the inputs go between samples: 'steps' (held at their jumps, linear "
        "elsewhere), 'previous' (held: a digital command) or 'linear'; one for all, or a table by channel",
    )
    delay: float = Field(
        default=0.0,
        description="the inputs reach the model this long after measured [s]; fit it as inputs.delay",
    )

    @model_validator(mode="after")
    def _known_hold(self):
        from .records import HOLDS

        given = self.hold.items() if isinstance(self.hold, dict) else [(None, self.hold)]
        for channel, hold in given:
            if hold not in HOLDS:
                where = "inputs.hold" if channel is None else f"inputs.hold.{channel}"
                raise ValueError(f"{where} = {hold!r}: allowed: {', '.join(map(repr, HOLDS))}")
        return self


#: The fitted parameter that delays the measured inputs (not a scenario key).
DELAY_KEY = "inputs.delay"


class Optimizer(Table):
    """The method, the global method's seed, and the most runs the fit makes in all
    (:func:`minimum_evaluations` at least)."""

    method: Literal["global", "local"] = Field(
        default="global",
        description="global: differential evolution, then a polish; local: bounded least squares from start",
    )
    seed: int = Field(default=0, ge=0, lt=2**63, description="the differential evolution's seed")
    max_evaluations: int = Field(default=20000, ge=1, description="the most runs the fit makes")


class FitFile(Table):
    """The fit file's contract (see the module)."""

    scenario: str = Field(description="the model: a preset or a scenario file")
    measurement: str | None = Field(
        default=None, description="the record (CSV, Parquet, MAT), relative to the fit file"
    )
    columns: dict[str, Any] = Field(
        default_factory=dict,
        description="the record's columns as ehsa's channels: CH = \"name\" or {name, scale}",
    )
    drop_nan: bool = Field(
        default=False, description="drop rows with NaN or infinite values instead of refusing the record"
    )
    overrides: dict[str, Any] = Field(default_factory=dict, description="scenario keys set for every run")
    inputs: Inputs = Field(default_factory=Inputs, description="the measured channels that drive the model")
    outputs: dict[str, float] = Field(
        min_length=1, description="channels compared, each with its noise σ [SI]"
    )
    parameters: dict[str, ParameterBounds] = Field(
        min_length=1, description="the unknowns: dotted scenario keys (or inputs.delay) with bounds"
    )
    optimizer: Optimizer = Field(default_factory=Optimizer, description="how the fit searches")
    thresholds: dict[str, float | Threshold] = Field(
        default_factory=dict,
        description="a fault where a parameter passes its limit (KEY = LIMIT, or {below = LIMIT})",
    )

    @model_validator(mode="before")
    @classmethod
    def _tables_of_overrides(cls, data):
        """``[overrides.solver]`` tables as dotted keys, as in a sweep file."""
        from .scenario.keys import dotted_tables

        if isinstance(data, dict) and isinstance(data.get("overrides"), dict):
            data = {**data, "overrides": dotted_tables(data["overrides"])}
        return data

    @model_validator(mode="after")
    def _consistent(self):
        inputs = [self.inputs.command] + ([self.inputs.load] if self.inputs.load else [])
        for role, name in zip(("inputs.command", "inputs.load"), inputs):
            if name not in CHANNELS or name == "t":
                raise ValueError(f"{role} = {name!r}: not a channel (allowed: {', '.join(CHANNELS)})")
        for name in self.inputs.hold if isinstance(self.inputs.hold, dict) else ():
            if name not in inputs:
                raise ValueError(
                    f"inputs.hold.{name}: not an input channel (the inputs: {', '.join(inputs)})"
                )
        for name, sigma in self.outputs.items():
            if name not in CHANNELS or name == "t":
                raise ValueError(f"outputs.{name}: not a channel (allowed: {', '.join(CHANNELS)})")
            if name in inputs:
                raise ValueError(f"outputs.{name}: drives the model ([inputs]); it cannot be compared too")
            if not 0 < sigma < math.inf:
                raise ValueError(f"outputs.{name} = {sigma!r}: the noise σ must be a finite number > 0 [SI]")
        for key in self.thresholds:
            if key not in self.parameters:
                raise ValueError(
                    f"thresholds.{key}: not a fitted parameter (allowed: {', '.join(self.parameters)})"
                )
        for key in self.parameters:
            if key in self.overrides:
                raise ValueError(f"parameters.{key}: also in [overrides]; give it in one place")
        return self


def final_runs(parameters: int) -> int:
    """The runs a fit makes after its optimizer: the fitted and the start runs, and the
    final Jacobian's two per parameter."""
    return 2 + 2 * parameters


def population(parameters: int) -> int:
    """The candidates of a generation of the differential evolution."""
    return POPULATION_PER_PARAMETER * parameters


def minimum_evaluations(method: str, parameters: int) -> int:
    """The fewest runs a fit can be given: the global method's first population and
    one generation, or the local method's run and Jacobian for one step; and the
    :func:`final_runs`."""
    first = 2 * population(parameters) if method == "global" else 1 + 2 * parameters
    return first + final_runs(parameters)


@dataclass(frozen=True, eq=False)
class Fit:
    """A validated fit: its file's contract and where its relative paths start."""

    spec: FitFile
    folder: Path

    @property
    def keys(self) -> list[str]:
        return list(self.spec.parameters)

    @property
    def lower(self) -> np.ndarray:
        return np.array([b.min for b in self.spec.parameters.values()])

    @property
    def upper(self) -> np.ndarray:
        return np.array([b.max for b in self.spec.parameters.values()])

    @cached_property
    def base(self) -> Scenario:
        """The scenario with the overrides."""
        source = self.spec.scenario
        beside = self.folder / source
        if (
            source not in presets()
            and not Path(source).is_absolute()
            and (beside.exists() or source.endswith(".toml"))
        ):
            source = str(beside)
        scenario = load_scenario(source, self.spec.overrides)
        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"scenario = {self.spec.scenario!r}: a fit needs a servomechanism scenario")
        return scenario

    @property
    def start(self) -> np.ndarray:
        """Each parameter's ``start``, or its value in the scenario."""
        return np.array(
            [
                b.start if b.start is not None else self._value_of(key)
                for key, b in self.spec.parameters.items()
            ]
        )

    def measurement_path(self) -> Path:
        if self.spec.measurement is None:
            raise ScenarioError("measurement: missing (the fit file names the measured record)")
        return self.folder / self.spec.measurement

    def read(self, path: str | Path | None = None) -> Measurement:
        """The record ``path`` (default: the fit file's), read with its columns."""
        return read_measurement(
            self.measurement_path() if path is None else path, self.spec.columns, self.spec.drop_nan
        )

    def check(self) -> None:
        """The checks that need the scenario: every parameter is a numeric key of it,
        none a key of a signal the record replaces, the budget allows a step, the local
        method starts within the bounds, every output is a channel it makes."""
        from .simulation import servo_channels

        base = self.base
        for key in self.keys:
            if key == DELAY_KEY:
                continue
            check_key(base, key, f"parameters.{key}")
            value = self._value_of(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(
                    f"parameters.{key}: not a number in the scenario ({value!r}); it cannot be fitted"
                )
        self._check_replaced_signals()
        optimizer = self.spec.optimizer
        needed = minimum_evaluations(optimizer.method, len(self.keys))
        if optimizer.max_evaluations < needed:
            p = len(self.keys)
            step = (
                f"a first population of {population(p)} candidates and one generation of as many"
                if optimizer.method == "global"
                else f"a run and a Jacobian of {2 * p} runs for one step"
            )
            raise ScenarioError(
                f"optimizer.max_evaluations = {optimizer.max_evaluations}: a {optimizer.method} fit of "
                f"{p} parameter{'s' * (p > 1)} needs at least {needed} runs ({step}, then the "
                f"final Jacobian's {2 * p} and the 2 reported runs)"
            )
        if self.spec.optimizer.method == "local":
            for key, start, b in zip(self.keys, self.start, self.spec.parameters.values()):
                if not b.min <= start <= b.max:
                    raise ScenarioError(
                        f"parameters.{key}: the local method starts at the scenario's value {start!r}, "
                        f"outside [{b.min!r}, {b.max!r}]; give start"
                    )
        made = servo_channels(base)
        for name in self.spec.outputs:
            if name not in made:
                raise ScenarioError(
                    f"outputs.{name}: the model does not make it (it makes {', '.join(made)})"
                )

    def _check_replaced_signals(self) -> None:
        """Refuse a parameter or an override of a signal the measured inputs replace: the
        record would silently undo it."""
        inputs = self.spec.inputs
        replaced = {"command": f"inputs.command = {inputs.command!r}"}
        if inputs.load is not None:
            replaced["load"] = f"inputs.load = {inputs.load!r}"
        for where, keys, verb in (
            ("parameters", self.keys, "fitted"),
            ("overrides", list(self.spec.overrides), "set"),
        ):
            for key in keys:
                table = key.partition(".")[0]
                if table in replaced:
                    raise ScenarioError(
                        f"{where}.{key}: the measured {table} ({replaced[table]}) drives the model "
                        f"in place of [{table}]; its keys cannot be {verb}"
                    )

    def resolved(self) -> dict[str, Any]:
        """The fit file resolved: its keys with their defaults."""
        return self.spec.model_dump(exclude_none=True)

    def _value_of(self, key: str) -> Any:
        """A parameter's value before the fit: the scenario's (the inputs' delay: the
        fit file's)."""
        if key == DELAY_KEY:
            return self.spec.inputs.delay
        table, _, name = key.partition(".")
        return getattr(getattr(self.base, table), name)


def load_fit(
    source: "str | Path | Mapping[str, Any] | Fit", overrides: Mapping[str, Any] | None = None
) -> Fit:
    """Read and validate a fit file (see the module for its keys).

    Parameters
    ----------
    source : str, pathlib.Path, mapping or Fit
        The fit file (TOML), its content (relative paths then start at the working
        folder), or a loaded fit (its paths still start at its file's folder).
    overrides : mapping, optional
        Dotted keys: of the fit file (``optimizer.method``, ``outputs.xj``…), or of the
        scenario (``friction.model``…), which join its ``[overrides]``.

    Returns
    -------
    Fit

    Raises
    ------
    ScenarioError
        Naming the key, the value and what is allowed.
    """
    if isinstance(source, Fit):
        data, folder = source.resolved(), source.folder
    elif isinstance(source, Mapping):
        data, folder = dict(source), Path.cwd()
    elif isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise ScenarioError(f"fit file {str(path)!r}: no such file")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, RecursionError) as error:
            raise ScenarioError(f"fit file {str(path)!r}: not valid TOML ({error})") from None
        folder = path.resolve().parent
    else:
        raise TypeError(
            f"identify(source): expected a fit file path, its tables or a Fit, got {type(source).__name__}"
        )
    data = _with_overrides(data, overrides or {})
    try:
        fit = Fit(FitFile.model_validate(data), folder)
    except ValidationError as error:
        raise ScenarioError(_describe(error.errors())) from None
    fit.check()
    return fit


def _with_overrides(data: dict, overrides: Mapping[str, Any]) -> dict:
    """``data`` with dotted ``overrides``: a scenario table's key joins
    ``[overrides]``, any other sets the fit file's key."""
    from .scenario import Scenario as model

    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"overrides = {overrides!r}: must be a table of dotted keys")
    data = json.loads(json.dumps(data, default=str))  # a deep copy of plain values
    scenario_tables = set(model.model_fields) - {"kind"}
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        if head in scenario_tables:
            data.setdefault("overrides", {})[key] = value
        elif rest and head in ("inputs", "outputs", "parameters", "optimizer", "thresholds", "columns"):
            table = data.setdefault(head, {})
            if not isinstance(table, dict):
                raise ScenarioError(f"override {key!r}: {head} is not a table in the fit file")
            if head == "parameters" and "." in rest[rest.find(".") + 1 :]:
                name, _, inner = rest.rpartition(".")
                table.setdefault(name, {})[inner] = value
            else:
                table[rest] = value
        elif not rest:
            data[head] = value
        else:
            raise ScenarioError(f"override {key!r}: neither a fit file key nor a scenario key")
    return data


def _describe(errors: list) -> str:
    clauses = []
    for error in errors:
        loc = ".".join(str(p) for p in error["loc"] if not str(p).startswith(("float", "Threshold")))
        if error["type"] == "value_error":
            message = str(error["ctx"]["error"])
            text = f"{loc}: {message}" if loc and not message.startswith(loc.split(".")[0]) else message
        else:
            text = clause(loc, error)
        if text not in clauses:
            clauses.append(text)
    return "; ".join(clauses)


# ------------------------------------------------------------ the objective
class BudgetSpent(Exception):
    """The runs an optimizer may make are spent: it stops there."""


@dataclass(eq=False)
class Objective:
    """The σ-weighted residuals of candidates: each a vector of parameter values,
    run through the batch core with the others of its call; at most ``budget`` runs in
    all (``limit`` while an optimizer spends its share), the lowest cost seen and its
    candidate (``best``), and why candidates had no finite cost (runs that could not be
    made, χ² that overflows in an output)."""

    record: Record
    keys: list[str]
    sigma: dict[str, float]
    budget: int = sys.maxsize
    evaluations: int = 0
    limit: int = field(init=False)
    best: tuple[float, np.ndarray | None] = (math.inf, None)
    unrunnable: int = 0
    first_error: str = ""
    overflows: Counter = field(default_factory=Counter)
    measured: np.ndarray = field(init=False)

    def __post_init__(self):
        self.limit = self.budget
        self.measured = np.concatenate([self.record.measurement[name] / s for name, s in self.sigma.items()])

    @property
    def points(self) -> int:
        return self.measured.size

    @property
    def left(self) -> int:
        """The runs that may still be made."""
        return self.limit - self.evaluations

    @contextmanager
    def capped(self, runs: int) -> Iterator[None]:
        """At most ``runs`` more runs within the block (:class:`BudgetSpent` beyond)."""
        saved, self.limit = self.limit, min(self.limit, self.evaluations + runs)
        try:
            yield
        finally:
            self.limit = saved

    def scenario(self, x: Sequence[float]) -> Scenario:
        """The model with the parameter values ``x`` (the inputs' delay moves the
        measured inputs' tables)."""
        values = dict(zip(self.keys, map(float, x)))
        delay = values.pop(DELAY_KEY, None)
        return self.record.scenario.updated(
            values if delay is None else {**values, **self.record.input_overrides(delay)}
        )

    def results(self, X: np.ndarray) -> list:
        """A run per row of ``X`` (a ``ScenarioError`` where it cannot be made), or
        :class:`BudgetSpent` if they would go beyond the limit."""
        import warnings

        from .errors import StabilityWarning
        from .simulation import simulate_many

        if self.evaluations + len(X) > self.limit:
            raise BudgetSpent
        scenarios: list = []
        for x in X:
            try:
                scenarios.append(self.scenario(x))
            except ScenarioError as error:
                scenarios.append(error)
        valid = [s for s in scenarios if not isinstance(s, ScenarioError)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StabilityWarning)
            runs = iter(simulate_many(valid, list(self.sigma), errors="keep"))
        self.evaluations += len(X)
        return [s if isinstance(s, ScenarioError) else next(runs) for s in scenarios]

    def weighted(self, result: Result) -> np.ndarray:
        """``(model − measured)/σ`` of a run, every output at every measured time."""
        model = self.record.sampled(result, list(self.sigma))
        return np.concatenate([model[name] / s for name, s in self.sigma.items()]) - self.measured

    def residuals(self, X: np.ndarray) -> np.ndarray:
        """:meth:`weighted` of each row of ``X``, a row each (NaN where the run cannot
        be made or its χ² reaches :data:`FAILED_COST`)."""
        R = np.full((len(X), self.points), np.nan)
        for k, result in enumerate(self.results(X)):
            if isinstance(result, ScenarioError):
                self.unrunnable += 1
                self.first_error = self.first_error or str(result)
                continue
            r = self.weighted(result)
            with np.errstate(over="ignore", invalid="ignore"):
                parts = {name: float(np.sum(part**2)) for name, part in self._by_output(r)}
            cost = sum(parts.values())
            if not cost < FAILED_COST:
                self.overflows[max(parts, key=lambda name: np.nan_to_num(parts[name], nan=math.inf))] += 1
                continue
            R[k] = r
            if cost < self.best[0]:
                self.best = (cost, np.array(X[k], float))
        return R

    def _by_output(self, r: np.ndarray) -> Iterator[tuple[str, np.ndarray]]:
        size = self.record.measurement.t.size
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


# ---------------------------------------------------------------- optimizers
@dataclass
class _Optimum:
    x: np.ndarray
    cost: float
    ended_well: bool
    message: str


def _budget_spent(objective: Objective, where: str) -> str:
    return f"stopped: evaluation budget of {objective.budget} runs spent {where}"


def _global(objective: Objective, fit: Fit, budget: int) -> _Optimum:
    """Differential evolution over the bounds, a generation per batch-core call, then a
    local polish kept where it lowers the cost; at most ``budget`` runs in all (a fifth
    for the polish, unless the evolution then has less than a generation)."""
    from scipy.optimize import differential_evolution

    lower, upper = fit.lower, fit.upper
    p = len(lower)
    began = objective.evaluations
    members = population(p)
    polish = min(budget // 5, 30 * (2 * p + 1))
    if budget - polish < 2 * members:
        polish = 0
    spread = np.ones(p)  # the population's spread, as fractions of the bounds

    def watch(intermediate_result) -> bool:
        spread[:] = np.ptp(intermediate_result.population, axis=0) / (upper - lower)
        return bool(np.all(spread < GLOBAL_XTOL))

    found = differential_evolution(
        lambda X: objective.costs(np.asarray(X).T),
        list(zip(lower, upper)),
        vectorized=True,
        updating="deferred",
        popsize=POPULATION_PER_PARAMETER,
        maxiter=(budget - polish - members) // members,
        tol=0.0,
        atol=0.0,
        mutation=(0.5, 1.0),
        recombination=0.9,
        seed=np.random.default_rng(fit.spec.optimizer.seed),
        polish=False,
        callback=watch,
    )
    shrunk = bool(np.all(spread < GLOBAL_XTOL))
    generations = f"{found.nit} generation{'s' * (found.nit != 1)}"
    if shrunk:
        message = (
            f"differential evolution: the population shrank within {GLOBAL_XTOL:g} of the bounds "
            f"in {generations}"
        )
    elif found.success:  # its own criterion: every candidate has the same cost
        message = f"differential evolution: every candidate had the same cost after {generations}"
    else:
        widest = int(np.argmax(spread))
        message = _budget_spent(
            objective,
            f"after {generations} of differential evolution, the population still "
            f"spanning {spread[widest]:.2g} of the bounds of {fit.keys[widest]}",
        )
    ended = (shrunk or found.success) and found.fun < FAILED_COST
    best = _Optimum(np.asarray(found.x, float), float(found.fun), ended, message)
    if found.fun >= FAILED_COST:
        return best
    left = budget - (objective.evaluations - began)
    if left >= 1 + 2 * p:
        polished = _local(objective, best.x, lower, upper, left)
        if polished.cost < best.cost:
            best = replace(
                best, x=polished.x, cost=polished.cost, message=best.message + "; polished by least squares"
            )
    return best


def _local(
    objective: Objective, start: np.ndarray, lower: np.ndarray, upper: np.ndarray, budget: int
) -> _Optimum:
    """Bounded least squares from ``start``, each Jacobian one batch-core call, until
    its tolerances or ``budget`` runs (then its lowest cost so far)."""
    from scipy.optimize import least_squares

    cache: dict[bytes, np.ndarray] = {}

    def fun(x):
        r = objective.residuals(np.atleast_2d(x))[0]
        if not np.all(np.isfinite(r)):
            r = np.full_like(r, math.sqrt(FAILED_COST / r.size))
        cache.clear()
        cache[np.asarray(x).tobytes()] = r
        return r

    def jac(x):
        r0 = cache.get(np.asarray(x).tobytes())
        if r0 is None:
            r0 = fun(x)
        return jacobian(objective, x, r0, lower, upper)[0]

    try:
        with objective.capped(budget):
            found = least_squares(
                fun,
                np.clip(start, lower, upper),
                jac=jac,
                bounds=(lower, upper),
                x_scale=upper - lower,
                method="trf",
                xtol=1e-10,
                ftol=1e-10,
                gtol=1e-10,
                max_nfev=budget,  # the budget stops it: every evaluation is a run at least
            )
    except BudgetSpent:
        cost, x = objective.best
        if x is None:
            return _Optimum(start, FAILED_COST, False, _budget_spent(objective, "in least squares"))
        return _Optimum(x, cost, False, _budget_spent(objective, "in least squares"))
    except ValueError as error:  # a start the runs cannot follow
        return _Optimum(start, FAILED_COST, False, f"least squares failed ({error})")
    cost = float(np.sum(found.fun**2))
    ended = found.status > 0 and cost < FAILED_COST
    return _Optimum(found.x, cost, ended, "least squares: " + found.message)


def jacobian(
    objective: Objective, x: np.ndarray, r0: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The residuals' Jacobian at ``x`` by central differences of step
    :data:`JACOBIAN_STEP` of the bounds (one-sided at a bound), its ``2p`` runs one
    batch-core call; and each column's jump, the relative difference of its forward
    and backward halves (0 where one side is missing)."""
    x = np.asarray(x, float)
    steps = JACOBIAN_STEP * (upper - lower)
    ahead = np.minimum(x + steps, upper)
    behind = np.maximum(x - steps, lower)
    p = x.size
    points = np.repeat(x[None, :], 2 * p, axis=0)
    points[np.arange(p), np.arange(p)] = ahead
    points[p + np.arange(p), np.arange(p)] = behind
    R = objective.residuals(points)
    R = np.where(np.isfinite(R), R, r0)  # a side that cannot be run counts as flat
    J = ((R[:p] - R[p:]) / (ahead - behind)[:, None]).T
    jumps = np.zeros(p)
    for k in range(p):
        if ahead[k] - x[k] >= 0.5 * steps[k] and x[k] - behind[k] >= 0.5 * steps[k]:
            forward = (R[k] - r0) / (ahead[k] - x[k])
            backward = (r0 - R[p + k]) / (x[k] - behind[k])
            size = max(np.linalg.norm(forward), np.linalg.norm(backward))
            jumps[k] = np.linalg.norm(forward - backward) / size if size > 0 else 0.0
    return J, jumps


def probe(
    objective: Objective,
    x: np.ndarray,
    cost: float,
    jumping: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[int, float, float] | None:
    """Where least squares stopped on a jumping Jacobian, the cost along each jumping
    parameter at :data:`PROBE_STEPS` of its bounds either way (one batch-core call): the
    parameter, value and cost of a point lower by more than 1 in χ² (significant at the
    stated noise: a stall), or None."""
    points = []
    for k in jumping:
        for step in PROBE_STEPS:
            for sign in (-1.0, 1.0):
                point = x.copy()
                point[k] = np.clip(x[k] + sign * step * (upper[k] - lower[k]), lower[k], upper[k])
                points.append((k, point))
    costs = objective.costs(np.array([point for _, point in points]))
    best = int(np.argmin(costs))
    if costs[best] < cost - 1.0:
        k, point = points[best]
        return int(k), float(point[k]), float(costs[best])
    return None


# ---------------------------------------------------------------- uncertainty
def covariance(J: np.ndarray, chi2: float, points: int, span: np.ndarray) -> np.ndarray:
    """``(JᵀJ)⁻¹·max(χ²/(N − p), 1)``, inverted in the bounds' scale with the smallest
    eigenvalues held at 10⁻¹⁴ of the largest (a combination the data do not see gets a
    huge, finite variance and its parameters a correlation of ±1). A parameter the
    outputs do not depend on at all (a zero column of ``J``) has an infinite variance
    and no covariance with the others."""
    p = J.shape[1]
    seen = np.any(J != 0, axis=0)
    C = np.diag(np.where(seen, 0.0, math.inf))
    if seen.any():
        scaled = J[:, seen] * span[seen]
        values, vectors = np.linalg.eigh(scaled.T @ scaled)
        inverse = (vectors / np.maximum(values, values.max() * 1e-14)) @ vectors.T
        variance = max(chi2 / max(points - p, 1), 1.0)
        with np.errstate(over="ignore"):  # bounds of a huge span: an infinite variance
            C[np.ix_(seen, seen)] = inverse * np.outer(span[seen], span[seen]) * variance
    return C


def correlation(C: np.ndarray) -> np.ndarray:
    """The correlation matrix of the covariance ``C``; NaN where a variance is infinite."""
    std = np.sqrt(np.diag(C))
    with np.errstate(invalid="ignore", divide="ignore"):
        R = C / np.outer(std, std)
    R = np.where(np.isfinite(R), R, np.nan)
    np.fill_diagonal(R, np.where(np.isfinite(std) & (std > 0), 1.0, np.nan))
    return R


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter: value, std, 95 % interval, where it started, its bounds,
    and whether the record determines it (``reason`` says why not)."""

    value: float
    std: float
    ci95: tuple[float, float]
    start: float
    min: float
    max: float
    identifiable: bool
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The estimate by name; no interval (None) where the std is infinite."""
        return {
            "value": self.value,
            "std": self.std,
            "ci95": list(self.ci95) if all(map(math.isfinite, self.ci95)) else None,
            "start": self.start,
            "min": self.min,
            "max": self.max,
            "identifiable": self.identifiable,
            **({"reason": self.reason} if self.reason else {}),
        }


def estimates(
    keys: list[str],
    x: np.ndarray,
    start: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    C: np.ndarray,
    J: np.ndarray,
    jumps: np.ndarray,
    converged: bool,
) -> dict[str, Estimate]:
    """Each parameter's :class:`Estimate`, judged by the rules of the module (none is
    identifiable where the fit did not converge)."""
    std = np.sqrt(np.diag(C))
    correlated = correlation(C)
    found = {}
    for k, key in enumerate(keys):
        low, high = x[k] - Z95 * std[k], x[k] + Z95 * std[k]
        scale = max(abs(x[k]), 0.01 * (upper[k] - lower[k]))
        reasons = [] if converged else ["the fit did not converge"]
        partners = [
            f"{other} ({correlated[k, j]:+.4f})"
            for j, other in enumerate(keys)
            if j != k and abs(correlated[k, j]) > CORRELATION_LIMIT
        ]
        if not np.any(J[:, k]):
            reasons.append("the outputs do not depend on it")
        elif std[k] / scale > RELATIVE_STD_LIMIT:
            reasons.append(f"relative std {std[k] / scale:.3g} above {RELATIVE_STD_LIMIT:g}")
        if partners:
            reasons.append(f"correlated above {CORRELATION_LIMIT:g} with {', '.join(partners)}")
        if np.any(J[:, k]) and low <= lower[k] and high >= upper[k]:
            reasons.append("its 95 % interval spans its bounds")
        if jumps[k] > JUMP_LIMIT:
            reasons.append(f"its derivative jumps ({jumps[k]:.2g}): the interval is not reliable")
        found[key] = Estimate(
            float(x[k]),
            float(std[k]),
            (float(low), float(high)),
            float(start[k]),
            float(lower[k]),
            float(upper[k]),
            not reasons,
            "; ".join(reasons),
        )
    return found


def verdict(estimate: Estimate, beyond: float) -> tuple[str, str]:
    """A threshold's verdict from its parameter's estimate, ``beyond`` the limit by
    ``beyond`` (negative: within it): ``"fault"`` or ``"healthy"`` where the estimate is
    identifiable, else ``"inconclusive"``; and why, where it is inconclusive."""
    if not estimate.identifiable:
        return "inconclusive", f"not identifiable: {estimate.reason}"
    return ("fault" if beyond > 0 else "healthy"), ""


def diagnosis(fit: Fit, found: Mapping[str, Estimate]) -> dict[str, dict[str, Any]]:
    """Each threshold's :func:`verdict` (and its ``reason`` where inconclusive),
    whether the estimate is beyond the limit (``exceeded``) and the probability that
    the true value is, ``Φ((value − limit)/std)`` (or its mirror for a lower limit)."""
    verdicts = {}
    for key, threshold in fit.spec.thresholds.items():
        if not isinstance(threshold, Threshold):
            threshold = Threshold(above=threshold)
        estimate = found[key]
        beyond = (
            estimate.value - threshold.limit
            if threshold.above is not None
            else threshold.limit - estimate.value
        )
        probability = float(ndtr(beyond / estimate.std)) if estimate.std > 0 else float(beyond > 0)
        said, reason = verdict(estimate, beyond)
        verdicts[key] = {
            "threshold": threshold.limit,
            "direction": "above" if threshold.above is not None else "below",
            "verdict": said,
            **({"reason": reason} if reason else {}),
            "exceeded": bool(beyond > 0),
            "probability": probability,
        }
    return verdicts


# ----------------------------------------------------------------- the result
@dataclass(frozen=True, eq=False)
class Identification:
    """A finished fit: ``parameters`` (each an :class:`Estimate`), their
    ``covariance`` and ``correlation`` (in the order of the fit file), the cost
    ``χ²`` and ``χ²/N``, the RMS error per output [SI], the run count and wall time, the
    verdict (``converged``, and ``message`` saying why not), why the optimizer stopped
    (``stopped``), the ``diagnosis``, the identified ``scenario`` and its run ``result``
    (with ``start_result``, the run from where the optimizer started)."""

    fit: Fit
    record: Record
    parameters: dict[str, Estimate]
    covariance: np.ndarray
    correlation: np.ndarray
    cost: float
    chi2_per_point: float
    points: int
    rms: dict[str, float]
    evaluations: int
    wall_time: float
    converged: bool
    message: str
    stopped: str
    diagnosis: dict[str, dict[str, Any]]
    scenario: Scenario
    result: Result
    start_result: Result | None

    def to_dict(self) -> dict[str, Any]:
        """What ``fit.json`` holds."""
        from . import __version__

        return {
            "parameters": {key: e.to_dict() for key, e in self.parameters.items()},
            "correlation": self.correlation.tolist(),
            "covariance": self.covariance.tolist(),
            "cost": self.cost,
            "chi2_per_point": self.chi2_per_point,
            "points": self.points,
            "rms": self.rms,
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
            "converged": self.converged,
            "message": self.message,
            "stopped": self.stopped,
            "diagnosis": self.diagnosis,
            "measurement": {"path": self.record.measurement.path, "sha256": self.record.measurement.digest},
            "ehsa_version": __version__,
            "fit": self.fit.resolved(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON, an infinite or undefined number as ``null``."""
        return json.dumps(_json_numbers(self.to_dict()), indent=1, allow_nan=False, default=str)

    def plot(self, path: str | Path | None = None):
        """Measured, start and fitted responses of each output and the fit's residuals
        (a matplotlib Figure, saved to ``path`` when given, by its suffix)."""
        from .plotting import plot_identification, save_figure

        figure = plot_identification(self)
        if path is not None:
            save_figure(figure, path, self.result.header())
        return figure

    def identified_toml(self) -> tuple[str, dict[str, np.ndarray]]:
        """The identified scenario as TOML whose signals read ``command.csv`` (and
        ``load.csv``) beside it, and those tables (time, value)."""
        import tomli_w

        from . import __version__

        tables = self.scenario.to_dict()
        signals = {}
        for name in ("command", "load"):
            signal = getattr(self.scenario, name)
            if signal.kind == "table":
                times, values = signal.data()
                signals[f"{name}.csv"] = np.column_stack([times, values])
                tables[name] = {"kind": "table", "file": f"{name}.csv"}
        header = (
            f"# The scenario identified by ehsa {__version__} from {self.record.measurement.path}\n"
            f"# (fit file of scenario {self.fit.spec.scenario!r}); ehsa run reproduces the fit.\n"
        )
        return header + tomli_w.dumps(tables), signals

    def report(self) -> str:
        """The fit as Markdown: the verdict, the parameters, the errors, the diagnosis."""
        return _report(self)

    def write(self, out: str | Path) -> dict[str, Path]:
        """``out/fit.json``, ``out/identified.toml`` (with its signal tables),
        ``out/fit.png`` and ``out/report.md``, all whole or none, in a folder that
        belongs to this fit (``identification_folder``)."""
        from .plotting import figure_writer

        out = Path(out)
        with identification_folder(out, self.fit, self.record.measurement):
            toml, signals = self.identified_toml()
            writes = {
                out / "fit.json": lambda tmp: tmp.write_text(self.to_json() + "\n", encoding="utf-8"),
                out / "identified.toml": lambda tmp: tmp.write_text(toml, encoding="utf-8"),
                **{out / name: _csv_writer(table) for name, table in signals.items()},
                out / "fit.png": figure_writer(self.plot(), self.result.header()),
                out / "report.md": lambda tmp: tmp.write_text(self.report(), encoding="utf-8"),
            }
            write_all_atomically(writes)
        return {path.name: path for path in writes}


def _csv_writer(table: np.ndarray):
    def write(tmp: Path) -> None:
        with tmp.open("w", encoding="utf-8") as out:
            out.write("t,value\n")
            out.writelines(f"{t!r},{v!r}\n" for t, v in table.tolist())

    return write


def _json_numbers(value: Any) -> Any:
    """``value`` with every infinite or NaN float as None: JSON has no such numbers."""
    if isinstance(value, dict):
        return {key: _json_numbers(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_numbers(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _chi2_meaning(chi2: float) -> str:
    """What ``χ²/N`` says of a fit, in words."""
    if chi2 > CHI2_LIMIT:
        return (
            "far above 1, so the model cannot follow the record or the minimum is false; "
            "the intervals below are not to be trusted."
        )
    if chi2 < 0.5:
        return (
            "well below 1: the residuals are smaller than the stated noise (the σ overstate "
            "it, or the record is noise-free); the intervals are those the stated σ imply."
        )
    return "close to 1: the residuals are as large as the stated noise."


def _verdict(fit: Identification) -> str:
    """Whether the fit converged, and how its optimizer ended, in words."""
    if fit.converged:
        return f"**Converged**: {fit.stopped}."
    ended = "" if fit.stopped in fit.message else f" The optimizer ended: {fit.stopped}."
    return f"**Not converged**: {fit.message}.{ended}"


def _report(fit: Identification) -> str:
    from . import __version__

    lines = [
        "# Identification",
        "",
        f"ehsa {__version__}; scenario `{fit.fit.spec.scenario}`, record `{fit.record.measurement.path}` "
        f"({fit.points} points), method `{fit.fit.spec.optimizer.method}`, {fit.evaluations} runs in "
        f"{fit.wall_time:.1f} s.",
        "",
        _verdict(fit) + f" χ²/N = {fit.chi2_per_point:.4g}: " + _chi2_meaning(fit.chi2_per_point),
    ]
    lines += [
        "",
        "| parameter | value | std | 95 % interval | start | bounds | identifiable |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, e in fit.parameters.items():
        verdict = "yes" if e.identifiable else f"no: {e.reason}"
        lines.append(
            f"| `{key}` | {e.value:.6g} | {e.std:.3g} | [{e.ci95[0]:.6g}, {e.ci95[1]:.6g}] | "
            f"{e.start:.6g} | [{e.min:.6g}, {e.max:.6g}] | {verdict} |"
        )
    lines += ["", "| output | σ | RMS error |", "|---|---|---|"]
    lines += [f"| `{name}` | {fit.fit.spec.outputs[name]:.3g} | {rms:.3g} |" for name, rms in fit.rms.items()]
    if fit.diagnosis:
        lines += [
            "",
            "## Diagnosis",
            "",
            "| parameter | limit | value | verdict | probability |",
            "|---|---|---|---|---|",
        ]
        for key, d in fit.diagnosis.items():
            said = f"{d['verdict']}: {d['reason']}" if "reason" in d else d["verdict"]
            lines.append(
                f"| `{key}` | {d['direction']} {d['threshold']:.6g} | {fit.parameters[key].value:.6g} | "
                f"{said} | {d['probability']:.3f} |"
            )
    lines += ["", "![fit](fit.png)", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- identify()
def identify(
    source: str | Path | Mapping[str, Any] | Fit,
    overrides: Mapping[str, Any] | None = None,
    measurement: Measurement | str | Path | None = None,
) -> Identification:
    """Fit the parameters of a fit file's model to its measured record.

    Parameters
    ----------
    source : str, pathlib.Path, mapping or Fit
        The fit file (see :mod:`ehsa.identification`), its tables, or a loaded :class:`Fit`.
    overrides : mapping, optional
        Dotted keys of the fit file or of the scenario (:func:`load_fit`).
    measurement : Measurement, str or pathlib.Path, optional
        Another record in place of the fit file's (read with its columns).

    Returns
    -------
    Identification
        The estimates with their intervals, the verdict, the diagnosis, the identified
        scenario and its run.
    """
    began = time.perf_counter()
    fit = source if isinstance(source, Fit) and not overrides else load_fit(source, overrides)
    if not isinstance(measurement, Measurement):
        measurement = fit.read(measurement)
    spec = fit.spec
    measurement.require(list(spec.outputs), "comparing the outputs")
    inputs = spec.inputs
    record = on_record(fit.base, measurement, inputs.command, inputs.load, inputs.hold, inputs.delay)
    objective = Objective(record, fit.keys, dict(spec.outputs), spec.optimizer.max_evaluations)
    lower, upper, start = fit.lower, fit.upper, np.clip(fit.start, fit.lower, fit.upper)
    share = objective.budget - final_runs(len(start))
    if spec.optimizer.method == "global":
        optimum = _global(objective, fit, share)
    else:
        optimum = _local(objective, start, lower, upper, share)
    if not optimum.cost < FAILED_COST:
        raise ScenarioError(f"identify: no candidate has a finite χ²: {objective.why_unfit()}")
    fitted, started = objective.results(np.array([optimum.x, start]))
    r0 = objective.weighted(fitted)
    cost = float(np.sum(r0**2))
    J, jumps = jacobian(objective, optimum.x, r0, lower, upper)
    problems = _problems(objective, fit, optimum, cost, jumps)
    C = covariance(J, cost, objective.points, upper - lower)
    found = estimates(fit.keys, optimum.x, start, lower, upper, C, J, jumps, not problems)
    residual = {name: record.sampled(fitted, [name])[name] - measurement[name] for name in spec.outputs}
    return Identification(
        fit,
        record,
        found,
        C,
        correlation(C),
        cost,
        cost / objective.points,
        objective.points,
        {name: float(np.sqrt(np.mean(e**2))) for name, e in residual.items()},
        objective.evaluations,
        time.perf_counter() - began,
        not problems,
        "; ".join(problems),
        optimum.message,
        diagnosis(fit, found),
        objective.scenario(optimum.x),
        fitted,
        None if isinstance(started, ScenarioError) else started,
    )


def _problems(objective: Objective, fit: Fit, optimum: _Optimum, cost: float, jumps: np.ndarray) -> list[str]:
    """Why the fit at ``optimum`` (its χ² ``cost``, its Jacobian's ``jumps``) is not
    converged; none where it is."""
    problems = [] if optimum.ended_well else [optimum.message]
    chi2 = cost / objective.points
    if chi2 > CHI2_LIMIT:
        problems.append(
            f"χ²/N = {chi2:.4g}, far above 1: the model cannot follow the record with these "
            "parameters, or the minimum is false"
        )
    jumping = np.flatnonzero(jumps > JUMP_LIMIT)
    if fit.spec.optimizer.method != "local" or not jumping.size:
        return problems
    names = ", ".join(fit.keys[k] for k in jumping)
    needed = 2 * len(PROBE_STEPS) * jumping.size
    if objective.left < needed:
        problems.append(
            f"the Jacobian jumps for {names} (a staircase cost: friction events move by whole steps) "
            f"and the evaluation budget leaves too few runs ({objective.left} of the {needed} needed) "
            "to probe the cost along them for a stall; raise optimizer.max_evaluations or use "
            "method = 'global'"
        )
        return problems
    stalled = probe(objective, optimum.x, cost, jumping, fit.lower, fit.upper)
    if stalled is not None:
        key, value, lower_cost = fit.keys[stalled[0]], stalled[1], stalled[2]
        problems.append(
            f"the Jacobian jumps for {key} (a staircase cost: friction events move by whole "
            f"steps) and least squares stalled there: {key} = {value:.6g} has χ² = "
            f"{lower_cost:.6g}, below the {cost:.6g} found; use method = 'global'"
        )
    return problems


#: The files :meth:`Identification.write` makes; the first, ``fit.json``, is put in
#: place last, so that a folder without it holds no finished fit.
OUTPUT_FILES = ("fit.json", "identified.toml", "command.csv", "load.csv", "fit.png", "report.md")


@contextmanager
def identification_folder(out: str | Path, fit: Fit, measurement: Measurement) -> Iterator[Path]:
    """Hold the folder ``out`` (its lock, :func:`ehsa._io.locked_folder`) for the
    identification of ``measurement`` under ``fit``: a second identification gets one
    clear line. Refuse a folder that holds another identification's results (of
    another fit file or record), a fleet's, or anything else; clear what a killed write
    of this kind left there (its temporaries and, without ``fit.json``, the files it
    had put in place)."""
    out = Path(out)
    with locked_folder(out, "identification"):
        _claim(out, fit, measurement)
        yield out


def _claim(out: Path, fit: Fit, measurement: Measurement) -> None:
    if (out / FLEET_MANIFEST).exists():
        raise ScenarioError(f"out = {str(out)!r}: holds a fleet's results; choose another folder", "out")
    interrupted = remove_temporaries(out, *OUTPUT_FILES)
    previous = out / "fit.json"
    if not previous.exists():
        if "fit.json" in interrupted:  # a write killed before its last file: none is a result
            for name in OUTPUT_FILES:
                (out / name).unlink(missing_ok=True)
        others = sorted(p.name for p in out.iterdir() if p.name != LOCK)
        if others:
            raise ScenarioError(
                f"out = {str(out)!r}: not empty and not an identification's folder (it holds "
                f"{', '.join(others[:3])}{'…' if len(others) > 3 else ''}); choose an empty or new folder",
                "out",
            )
        return
    try:
        theirs = json.loads(previous.read_text(encoding="utf-8"))
        same = (
            theirs.get("fit") == json.loads(json.dumps(fit.resolved()))
            and theirs.get("measurement", {}).get("sha256") == measurement.digest
        )
    except (OSError, ValueError, AttributeError):
        same = False
    if not same:
        raise ScenarioError(
            f"out = {str(out)!r}: holds another identification's results (its fit.json is of "
            "another fit file or record); choose another folder",
            "out",
        )


# ------------------------------------------------------------------- fleets
#: The file of a fleet's folder that records the fleet.
FLEET_MANIFEST = "fleet.json"


@dataclass(frozen=True, eq=False)
class Fleet:
    """The identification of every record of a list with one fit file, one row each in
    ``identified.parquet`` (a :class:`ehsa.jobs.Job`)."""

    fit: Fit
    files: tuple[str, ...]
    digests: tuple[str, ...]

    noun = "fleet"
    manifest_name = FLEET_MANIFEST
    table_name = "identified.parquet"
    keeps_traces = False
    largest_chunk = 1  # a record a chunk: each is seconds of work, and resumes alone
    fewer_runs = "identify fewer records"

    @property
    def runs(self) -> int:
        return len(self.files)

    @cached_property
    def column_types(self) -> dict[str, str]:
        """The columns of ``identified.parquet`` and their Arrow types."""
        types = {"run": "int64", "file": "string", "status": "string", "message": "string"}
        for key in self.fit.keys:
            types.update({key: "float64", f"{key}.std": "float64", f"{key}.identifiable": "bool_"})
        types.update(cost="float64", chi2_per_point="float64", converged="bool_", evaluations="int64")
        for key in self.fit.spec.thresholds:
            types.update(
                {f"{key}.verdict": "string", f"{key}.exceeded": "bool_", f"{key}.probability": "float64"}
            )
        return types

    @cached_property
    def schema(self):
        import pyarrow as pa

        return pa.schema([(name, getattr(pa, kind)()) for name, kind in self.column_types.items()])

    def trace_bytes_per_run(self) -> int:
        return 0

    def resolved(self) -> dict[str, Any]:
        """The fit file resolved, its scenario, and every record by path and content."""
        return {
            "fit": self.fit.resolved(),
            "scenario": self.fit.base.to_dict(),
            "records": [{"path": f, "sha256": d} for f, d in zip(self.files, self.digests)],
        }

    def run_chunk(self, runs: range) -> tuple[list[dict[str, Any]], None]:
        """A row per record: its estimates and verdict, or why it could not be fitted."""
        rows = []
        for run in runs:
            row: dict[str, Any] = dict.fromkeys(self.column_types)
            row.update(run=run, file=self.files[run])
            try:
                found = identify(self.fit, measurement=self.files[run])
            except ScenarioError as error:
                row.update(status="invalid", message=str(error))
                rows.append(row)
                continue
            except Exception as error:  # one record's unforeseen failure must not stop the fleet
                from .simulation import run_failure

                row.update(status="failed", message=str(run_failure(error)))
                rows.append(row)
                continue
            for key, e in found.parameters.items():
                row.update({key: e.value, f"{key}.std": e.std, f"{key}.identifiable": e.identifiable})
            for key, d in found.diagnosis.items():
                row.update(
                    {
                        f"{key}.verdict": d["verdict"],
                        f"{key}.exceeded": d["exceeded"],
                        f"{key}.probability": d["probability"],
                    }
                )
            row.update(
                status="ok" if found.converged else "not converged",
                message=found.message,
                cost=found.cost,
                chi2_per_point=found.chi2_per_point,
                converged=found.converged,
                evaluations=found.evaluations,
            )
            rows.append(row)
        return rows, None


def fleet(
    source: str | Path | Mapping[str, Any],
    measurements: str | Sequence[str | Path],
    overrides: Mapping[str, Any] | None = None,
) -> Fleet:
    """The fleet of the records ``measurements`` (a glob pattern such as
    ``"records/*.csv"``, or a list of paths) under the fit file ``source``."""
    import glob
    import hashlib

    fit = load_fit(source, overrides)
    if isinstance(measurements, (str, Path)):
        files = sorted(glob.glob(str(measurements)))
        if not files:
            raise ScenarioError(f"measurements = {str(measurements)!r}: no file matches", "measurements")
    else:
        files = [str(f) for f in measurements]
        if not files:
            raise ScenarioError("measurements: an empty list", "measurements")
    digests = []
    for name in files:
        path = Path(name)
        if not path.is_file():
            raise ScenarioError(f"measurements: {name!r} is not a file", "measurements")
        digest = hashlib.sha256()
        with path.open("rb") as content:
            for block in iter(lambda: content.read(2**20), b""):
                digest.update(block)
        digests.append(digest.hexdigest())
    return Fleet(fit, tuple(str(Path(f).resolve()) for f in files), tuple(digests))


def identify_fleet(
    fleet: Fleet,
    out: str | Path,
    workers: int | None = None,
    resume: bool = False,
    progress=None,
    scheduler: str | None = None,
    timeout: float | None = None,
) -> Path:
    """Identify every record of ``fleet`` into the folder ``out``, resumable like a
    sweep (:mod:`ehsa.jobs`): on ``workers`` local processes (default: one per core)
    or on the Dask cluster at ``scheduler``.

    Returns
    -------
    pathlib.Path
        ``out/identified.parquet``: a row per record (``file``, ``status``,
        ``message``, each parameter's value, std and identifiability, the cost, ``χ²/N``,
        the verdict, and each threshold's verdict, whether the estimate is beyond it and
        the probability).
    """
    import os

    from .jobs import CLUSTER_TIMEOUT, run_job

    if not isinstance(fleet, Fleet):
        raise TypeError(
            f"identify_fleet(fleet): expected a Fleet from ehsa.fleet(), got {type(fleet).__name__}"
        )
    workers = min(os.cpu_count() or 1, fleet.runs) if workers is None else workers
    return run_job(
        fleet,
        Path(out),
        workers,
        resume,
        None,
        progress,
        scheduler,
        CLUSTER_TIMEOUT if timeout is None else timeout,
    )
