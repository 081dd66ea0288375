"""The fit file: its contract (TOML tables validated by pydantic), and a validated fit
(:class:`Fit`) with the folder its relative paths start from."""

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from .._table import Table, clause
from ..errors import ScenarioError
from ..measurement import CHANNELS, Measurement, Measurements, read_measurement
from ..scenario import Scenario, check_key, load_scenario, presets

#: The channels an input or an output can be: every channel but the time ``t``.
SIGNALS = [name for name in CHANNELS if name != "t"]

#: Candidates per parameter in each generation of the differential evolution.
POPULATION_PER_PARAMETER = 8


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
        from ..records import HOLDS

        given = self.hold.items() if isinstance(self.hold, dict) else [(None, self.hold)]
        for channel, hold in given:
            if hold not in HOLDS:
                where = "inputs.hold" if channel is None else f"inputs.hold.{channel}"
                raise ValueError(f"{where} = {hold!r}: allowed: {', '.join(map(repr, HOLDS))}")
        return self


#: The fitted parameter that delays the measured inputs (not a scenario key).
DELAY_KEY = "inputs.delay"
#: A fitted parameter ``offsets.CHANNEL`` is the offset [SI] of an output's sensor: the
#: record reads the model's channel plus it. A nuisance, never a fault.
OFFSET_TABLE = "offsets"


#: In a fit of several records, each record's own parameter: ``KEY@k``, ``k`` the record's
#: place in the ``measurement`` list (from 1).
RECORD_MARK = "@"


def offset_channel(key: str) -> str | None:
    """The output channel whose sensor offset the parameter ``key`` is (None: not one);
    ``offsets.xj@2``, record 2's, is of ``xj``."""
    table, _, channel = key.partition(".")
    return channel.partition(RECORD_MARK)[0] if table == OFFSET_TABLE else None


def record_key(key: str, record: int) -> str:
    """The parameter ``key`` of the record ``record`` (from 0) of a fit of several: its
    own for a sensor's offset (``offsets.xj@2``), the shared one otherwise."""
    return f"{key}{RECORD_MARK}{record + 1}" if offset_channel(key) is not None else key


class Optimizer(Table):
    """The method, the global method's seed, and the most runs the fit makes in all
    (:func:`minimum_evaluations` at least)."""

    method: Literal["global", "local"] = Field(
        default="global",
        description="global: differential evolution, then a polish; local: bounded least squares from start",
    )
    seed: int = Field(default=0, ge=0, lt=2**63, description="the differential evolution's seed")
    horizons: int = Field(
        default=5,
        ge=1,
        le=12,
        description="stages of the growing horizon: the fit over the record's first 1/2^(n − 1), then over "
        "twice as much from there, to the whole record (1: the whole record at once)",
    )
    max_evaluations: int = Field(default=20000, ge=1, description="the most runs the fit makes")


class Validation(Table):
    """What the fit leaves out to judge the fitted model on (:mod:`ehsa.health.quality`):
    a time ``window`` of the record, whose samples the fit skips, or a second
    ``record``, run with the fitted parameters and driven as ``[inputs]`` say."""

    window: list[float] | None = Field(
        default=None,
        min_length=2,
        max_length=2,
        description="held out, [t0, t1]: the record's samples with t0 ≤ t ≤ t1 [s, the record's times] "
        "are not fitted; the fitted model is judged on them",
    )
    record: str | None = Field(
        default=None,
        description="a second record (relative to the fit file, read with [columns]) the fitted model "
        "is judged on",
    )

    @model_validator(mode="after")
    def _one(self):
        if (self.window is None) == (self.record is None):
            raise ValueError("validation: give one of window = [t0, t1] or record = FILE")
        if self.window is not None:
            t0, t1 = self.window
            if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
                raise ValueError(
                    f"validation.window = [{t0!r}, {t1!r}]: must be two finite times [s], t0 below t1"
                )
        return self


class IntervalOptions(Table):
    """How the 95 % intervals are made: the profile likelihood (each parameter held at
    trial values, the others re-fitted) or the linearised covariance (a fast estimate);
    how the noise scale is corrected for correlated residuals; the most runs the profile
    makes."""

    method: Literal["profile", "linear"] = Field(
        default="profile",
        description="profile: the profile likelihood's interval (asymmetric where the cost is); "
        "linear: value ± 1.96·std from the Jacobian (a fast estimate)",
    )
    correlation: Literal["prewhitened", "bartlett", "block-bootstrap", "none"] = Field(
        default="prewhitened",
        description="the residuals' long-run variance factor that widens the noise: the Bartlett kernel "
        "with Andrews' bandwidth after AR(1) prewhitening, the kernel alone, a moving-block bootstrap, "
        "or none (white residuals)",
    )
    max_evaluations: int = Field(default=2000, ge=0, description="the most runs the profile makes")
    step_check: bool = Field(
        default=False,
        description="widen each interval by the error the model's step makes in the estimate: "
        "the optimum's shift in a run at half the step, doubled (Richardson, first order); one run "
        "more. For records the model did not make at its own step (an actuator's, another tool's)",
    )


class FitFile(Table):
    """The fit file's contract (see the module)."""

    scenario: str = Field(description="the model: a preset or a scenario file")
    measurement: str | list[str] | None = Field(
        default=None,
        description="the record (CSV, Parquet, MAT), relative to the fit file; or a list of records of "
        "one unit, fitted together: the parameters shared, each record's sensor offsets its own "
        "(offsets.CHANNEL@k)",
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
        min_length=1,
        description="the unknowns: dotted scenario keys, inputs.delay or offsets.CHANNEL (an output's "
        "sensor offset, a nuisance) with bounds",
    )
    optimizer: Optimizer = Field(default_factory=Optimizer, description="how the fit searches")
    intervals: IntervalOptions = Field(
        default_factory=IntervalOptions, description="how the 95 % intervals are made"
    )
    thresholds: dict[str, float | Threshold] = Field(
        default_factory=dict,
        description="a fault where a parameter passes its limit (KEY = LIMIT, or {below = LIMIT})",
    )
    validation: Validation | None = Field(
        default=None, description="a held-out window of the record, or a second record, to judge the fit on"
    )

    @model_validator(mode="before")
    @classmethod
    def _tables_of_overrides(cls, data):
        """``[overrides.solver]`` tables as dotted keys, as in a sweep file."""
        from ..scenario.keys import dotted_tables

        if isinstance(data, dict) and isinstance(data.get("overrides"), dict):
            data = {**data, "overrides": dotted_tables(data["overrides"])}
        return data

    @model_validator(mode="after")
    def _records(self):
        if isinstance(self.measurement, list):
            if not self.measurement:
                raise ValueError("measurement = []: name a record, or a list of records of one unit")
            for k, name in enumerate(self.measurement):
                if name in self.measurement[:k]:
                    raise ValueError(f"measurement: {name!r} is listed twice; list each record once")
        return self

    @model_validator(mode="after")
    def _consistent(self):
        inputs = [self.inputs.command] + ([self.inputs.load] if self.inputs.load else [])
        for role, name in zip(("inputs.command", "inputs.load"), inputs):
            if name not in CHANNELS or name == "t":
                raise ValueError(f"{role} = {name!r}: not a channel (allowed: {', '.join(SIGNALS)})")
        for name in self.inputs.hold if isinstance(self.inputs.hold, dict) else ():
            if name not in inputs:
                raise ValueError(
                    f"inputs.hold.{name}: not an input channel (the inputs: {', '.join(inputs)})"
                )
        for name, sigma in self.outputs.items():
            if name not in CHANNELS or name == "t":
                raise ValueError(f"outputs.{name}: not a channel (allowed: {', '.join(SIGNALS)})")
            if name in inputs:
                raise ValueError(f"outputs.{name}: drives the model ([inputs]); it cannot be compared too")
            if not 0 < sigma < math.inf:
                raise ValueError(f"outputs.{name} = {sigma!r}: the noise σ must be a finite number > 0 [SI]")
        for key in self.parameters:
            channel = offset_channel(key)
            if channel is not None and RECORD_MARK in key:
                raise ValueError(
                    f"parameters.{key}: give offsets.{channel} once; with several records each "
                    f"record's offset is fitted as offsets.{channel}{RECORD_MARK}k"
                )
            if channel is not None and channel not in self.outputs:
                raise ValueError(
                    f"parameters.{key}: the offset of a compared output's sensor (the outputs: "
                    f"{', '.join(self.outputs)})"
                )
        for key in self.thresholds:
            if offset_channel(key) is not None:
                raise ValueError(f"thresholds.{key}: a sensor's offset is a nuisance, never a fault")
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
    def measurements(self) -> list[str]:
        """The records the fit file names (none, one, or several fitted together)."""
        given = self.spec.measurement
        return [] if given is None else [given] if isinstance(given, str) else list(given)

    @property
    def record_count(self) -> int:
        """The records fitted together (1 where the fit file names one or none)."""
        return max(len(self.measurements), 1)

    @property
    def bounds(self) -> dict[str, ParameterBounds]:
        """The fitted parameters and their bounds: those of ``[parameters]``, each
        sensor's offset once per record where there are several (``record_key``)."""
        count = self.record_count
        return {
            (record_key(key, k) if count > 1 else key): b
            for key, b in self.spec.parameters.items()
            for k in (range(count) if count > 1 and offset_channel(key) is not None else [0])
        }

    @property
    def keys(self) -> list[str]:
        return list(self.bounds)

    @property
    def lower(self) -> np.ndarray:
        return np.array([b.min for b in self.bounds.values()])

    @property
    def upper(self) -> np.ndarray:
        return np.array([b.max for b in self.bounds.values()])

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
            [b.start if b.start is not None else self._value_of(key) for key, b in self.bounds.items()]
        )

    def measurement_path(self) -> Path:
        if not self.measurements:
            raise ScenarioError("measurement: missing (the fit file names the measured record)")
        return self.folder / self.measurements[0]

    def read(self, path: str | Path | None = None) -> Measurement:
        """The record ``path`` (default: the fit file's; its records as one
        ``Measurements`` where it lists several), read with its columns."""
        if path is None and self.record_count > 1:
            return Measurements.of([self.read(self.folder / name) for name in self.measurements])
        return read_measurement(
            self.measurement_path() if path is None else path, self.spec.columns, self.spec.drop_nan
        )

    def check(self) -> None:
        """The checks that need the scenario: every parameter is a numeric key of it,
        none a key of a signal the record replaces, the budget allows a step, the local
        method starts within the bounds, every output is a channel it makes."""
        from ..simulation import servo_channels

        base = self.base
        for key in self.keys:
            if key == DELAY_KEY or offset_channel(key) is not None:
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
        if self.keys and optimizer.max_evaluations < needed:  # (a diagnosis checks each model's)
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
            for key, start, b in zip(self.keys, self.start, self.bounds.values()):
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
        fit file's; a sensor's offset: 0)."""
        if key == DELAY_KEY:
            return self.spec.inputs.delay
        if offset_channel(key) is not None:
            return 0.0
        table, _, name = key.partition(".")
        return getattr(getattr(self.base, table), name)


def load_fit(
    source: "str | Path | Mapping[str, Any] | Fit",
    overrides: Mapping[str, Any] | None = None,
    model: type[FitFile] = FitFile,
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
    model : type, optional
        The file's contract: ``FitFile``, or one that extends it (a diagnosis).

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
        fit = Fit(model.model_validate(data), folder)
    except ValidationError as error:
        raise ScenarioError(_describe(error.errors())) from None
    fit.check()
    return fit


def _with_overrides(data: dict, overrides: Mapping[str, Any]) -> dict:
    """``data`` with dotted ``overrides``: a scenario table's key joins
    ``[overrides]``, any other sets the fit file's key."""
    from ..scenario import Scenario as model

    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"overrides = {overrides!r}: must be a table of dotted keys")
    data = json.loads(json.dumps(data, default=str))  # a deep copy of plain values
    scenario_tables = set(model.model_fields) - {"kind"}
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        if head in scenario_tables:
            data.setdefault("overrides", {})[key] = value
        elif rest and head in (
            "inputs", "outputs", "parameters", "optimizer", "intervals", "thresholds", "columns", "faults",
            "diagnosis", "validation",
        ):  # fmt: skip
            table = data.setdefault(head, {})
            if not isinstance(table, dict):
                raise ScenarioError(f"override {key!r}: {head} is not a table in the fit file")
            if head in ("parameters", "faults") and "." in rest[rest.find(".") + 1 :]:
                name, _, inner = rest.rpartition(".")
                table.setdefault(name, {})[inner] = value
            else:
                table[rest] = value
        elif not rest:
            data[head] = value
        else:
            raise ScenarioError(f"override {key!r}: neither a fit file key nor a scenario key")
    return data


def _union_member(part) -> bool:
    """Whether a part of an error's location is the alternative of a union pydantic
    tried (``float``, ``Threshold``, ``str``, ``dict[str,str]``, a validated table's
    ``function-after[_one(), Threshold]``), not a key."""
    return part in ("float", "Threshold", "str") or str(part).startswith(("dict[", "function-after["))


def _describe(errors: list) -> str:
    clauses = []
    for error in errors:
        loc = ".".join(str(p) for p in error["loc"] if not _union_member(p))
        if error["type"] == "value_error":
            message = str(error["ctx"]["error"])
            text = f"{loc}: {message}" if loc and not message.startswith(loc.split(".")[0]) else message
        else:
            text = clause(loc, error)
        if text not in clauses:
            clauses.append(text)
    return "; ".join(clauses)
