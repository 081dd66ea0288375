"""Diagnosis: which of a list of candidate faults a record shows, how sure that is, and
when the record cannot say.

A diagnosis file is a fit file whose ``[faults]`` table
names the candidate faults, each a numeric scenario key with its bounds and its limit,
``"degradation.torque_motor_loss" = { min = 0.0, max = 0.5, above = 0.1 }`` (``below``
for a limit from under); its ``[parameters]``, optional here, are the healthy unknowns
that every model fits too (nuisances: a sensor's offset, the input delay). The healthy
model (the nuisances alone) and each candidate (the nuisances and that fault; each pair
too where ``[diagnosis] pairs = true``) are fitted to the record: a candidate's values
are scanned across its bounds in one batch of runs, then fitted by least squares from
the best of them, each model in at most ``[optimizer] max_evaluations`` runs
(``MODEL_EVALUATIONS``, 3000, unless said; a model that needs more is not converged, so
not adequate). Each candidate is compared with the healthy model by the likelihood
ratio ``Λ = (χ²₀ − χ²)/s²``, ``s² = max(1, χ²/N)`` of the best model (the
discrepancy between the model and the record widens the noise), against the χ²
quantile of its extra parameters at the level ``[diagnosis] significance``. The verdict
is one of:

- ``healthy``: the healthy model is adequate, no candidate improves on it significantly,
  and the record shows each fault's parameter well enough that its interval keeps clear
  of the limit; or the candidates that do improve on it (the best and those that explain
  the record as well) are adequate and lie within their limits (a drift, not a fault:
  a slight difference between the model and the servo that any of them absorbs);
- ``fault``: one candidate improves significantly on the healthy model and on every
  other, its model is adequate, and its value lies beyond the limit with a probability
  of at least 0.95 (its magnitude, interval and that probability are given);
- ``ambiguous``: several candidates explain the record equally well (their χ² differ
  by less than the test's quantile), and not every one of them lies within its limit
  with probability 0.95: the set, and the channel whose record would separate them
  (where their fitted models differ most);
- ``unknown``: no candidate (nor the healthy model) is adequate: a fault outside the
  list, or a model that does not follow the record; the residuals show where;
- ``inconclusive``: the record does not show what a fault changes well enough to tell
  (its interval reaches its limit), or the best candidate's value is too close to its
  limit to call.

A model is *adequate* as :mod:`ehsa.health.quality` judges it: its fit converged, and
in each output its ``χ²/N`` stays within :data:`~ehsa.health.quality.ADEQUATE_CHI2` of
the noise the file states, its residuals are white or nearly so, and it follows the
held-out part (``[validation]``) as well.
"""

import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator
from scipy.stats import chi2 as chi_squared

from .._io import write_all_atomically
from .._table import Table
from ..errors import ScenarioError
from ..measurement import Measurement, Measurements
from ..result import TRACES
from .fitfile import Fit, FitFile, Optimizer, ParameterBounds, load_fit, offset_channel
from .identification import Identification, identify, json_numbers, result_folder
from .joint import objective_on, record_fits, records_of
from .quality import ADEQUATE_CHI2, Quality, assess, held_out

#: A fault is called where its value lies beyond its limit with this probability;
#: healthy where it does with less than one minus it.
CALL_PROBABILITY = 0.95
#: The verdicts a diagnosis gives.
VERDICTS = ("healthy", "fault", "ambiguous", "unknown", "inconclusive")


# ------------------------------------------------------------ the diagnosis file
class Fault(Table):
    """A candidate fault: its bounds and its limit (``above`` or ``below``)."""

    min: float = Field(description="lower bound of the fitted value")
    max: float = Field(description="upper bound of the fitted value")
    above: float | None = Field(default=None, description="a fault above this limit")
    below: float | None = Field(default=None, description="a fault below this limit")

    @model_validator(mode="after")
    def _bounded_and_one_limit(self):
        if not self.min < self.max:
            raise ValueError(f"min = {self.min!r}, max = {self.max!r}: min must be below max")
        if (self.above is None) == (self.below is None):
            raise ValueError("give one of above = LIMIT or below = LIMIT")
        if not self.min <= self.limit <= self.max:
            raise ValueError(f"the limit {self.limit!r} must lie within [{self.min!r}, {self.max!r}]")
        return self

    @property
    def limit(self) -> float:
        return self.above if self.above is not None else self.below

    def beyond(self, value: float) -> float:
        """How far ``value`` lies beyond the limit (negative: within it)."""
        return value - self.limit if self.above is not None else self.limit - value


class DiagnosisOptions(Table):
    """How the candidates are searched and compared."""

    pairs: bool = Field(default=False, description="also fit each pair of candidate faults")
    significance: float = Field(
        default=0.01,
        gt=0,
        lt=0.5,
        description="the level of the likelihood-ratio test a candidate must pass against the healthy model",
    )
    grid: int = Field(
        default=12, ge=3, le=200, description="values of a candidate scanned across its bounds before its fit"
    )


#: The most runs one model's fit makes in a diagnosis unless ``[optimizer]
#: max_evaluations`` says otherwise. The candidates that explain a record converge in a
#: few hundred runs; one that cannot fit it may crawl for ten thousand (on another
#: simulator's records, one candidate took 189 s of a 218 s diagnosis), and one stopped
#: by this budget is not converged, so not adequate.
MODEL_EVALUATIONS = 3000


class DiagnosisOptimizer(Optimizer):
    """Each model's least squares (always local: the scan of each candidate's values
    stands for the global search) and its budget."""

    method: Literal["local"] = Field(
        default="local", description="local: bounded least squares from the best scanned value"
    )
    max_evaluations: int = Field(
        default=MODEL_EVALUATIONS, ge=1, description="the most runs each model's fit makes (its scan aside)"
    )


class DiagnosisFile(FitFile):
    """A diagnosis file: a fit file whose ``[faults]`` are the candidates and whose
    ``[parameters]`` (optional) are the nuisances every model fits."""

    optimizer: DiagnosisOptimizer = Field(
        default_factory=DiagnosisOptimizer, description="each model's least squares and its budget"
    )
    parameters: dict[str, ParameterBounds] = Field(
        default_factory=dict, description="the healthy unknowns every model fits too (nuisances)"
    )
    faults: dict[str, Fault] = Field(min_length=1, description="the candidate faults, each a scenario key")
    diagnosis: DiagnosisOptions = Field(default_factory=DiagnosisOptions, description="how they are compared")

    @model_validator(mode="before")
    @classmethod
    def _no_thresholds(cls, data):
        if isinstance(data, dict) and data.get("thresholds"):
            raise ValueError("thresholds: a diagnosis file gives its limits in [faults]")
        return data

    @model_validator(mode="after")
    def _faults_apart(self):
        for key in self.faults:
            if key in self.parameters:
                raise ValueError(f"faults.{key}: also in [parameters]; a fault is not a nuisance")
            if offset_channel(key) is not None:
                raise ValueError(f"faults.{key}: a sensor's offset is a nuisance, never a fault")
        return self


def load_diagnosis(source: str | Path | Mapping[str, Any], overrides: Mapping[str, Any] | None = None) -> Fit:
    """Read and validate a diagnosis file (its keys: see the module), its candidate
    faults checked as numeric keys of the scenario."""
    fit = load_fit(source, overrides, DiagnosisFile)
    for group in _groups(fit.spec):
        _candidate_fit(fit, group, {}).check()
    return fit


def _groups(spec: DiagnosisFile) -> list[tuple[str, ...]]:
    """The candidates: each fault alone, and each pair where ``[diagnosis] pairs``."""
    groups = [(key,) for key in spec.faults]
    return groups + list(combinations(spec.faults, 2)) if spec.diagnosis.pairs else groups


def _candidate_fit(fit: Fit, faults: Sequence[str], starts: Mapping[str, float]) -> Fit:
    """The fit of the nuisances and the candidate ``faults``, each from ``starts`` where
    it has one, by the diagnosis file's ``[optimizer]`` (local, its budget per model)."""
    spec = fit.spec
    tables = spec.model_dump(exclude={"faults", "diagnosis", "thresholds", "parameters"}, exclude_none=True)
    parameters = {key: b.model_dump(exclude_none=True) for key, b in spec.parameters.items()}
    for key in faults:
        parameters[key] = {"min": spec.faults[key].min, "max": spec.faults[key].max}
    for key, start in starts.items():
        parameters[key]["start"] = start
    return Fit(FitFile.model_validate({**tables, "parameters": parameters}), fit.folder)


# ----------------------------------------------------------------- the models
@dataclass(frozen=True, eq=False)
class Model:
    """A model fitted to the record: the candidate ``faults`` it adds to the nuisances
    (none: the healthy model), its fit (None where it has no free parameter), its
    ``outputs`` as the record's sensors read them at the measured times, its χ², χ²/N
    and its ``quality`` (:mod:`ehsa.health.quality`): whether it is adequate, and the
    ``reasons`` why not."""

    faults: tuple[str, ...]
    fit: Identification | None
    outputs: dict[str, np.ndarray]
    cost: float
    chi2_per_point: float
    quality: Quality

    @property
    def adequate(self) -> bool:
        return self.quality.adequate

    @property
    def reasons(self) -> list[str]:
        return self.quality.reasons

    @property
    def name(self) -> str:
        return " + ".join(self.faults) or "healthy"


def _healthy(fit: Fit, measurement: Measurement) -> Model:
    """The healthy model: the nuisances fitted, or the scenario's one run."""
    if fit.spec.parameters:
        return _fitted((), identify(_candidate_fit(fit, (), {}), measurement=measurement))
    held = held_out(fit, measurement)
    objective = objective_on(fit, measurement, sys.maxsize, held.kept)
    (run,) = objective.results(np.empty((1, 0)))
    if isinstance(run, ScenarioError):
        raise run
    cost = float(np.sum(objective.weighted(run) ** 2))
    none = np.empty(0)
    quality = assess(objective, record_fits(objective, run, run, none, none), none, [], held)
    return Model((), None, objective.sampled(run), cost, cost / objective.points, quality)


def _fitted(faults: tuple[str, ...], found: Identification) -> Model:
    """A fitted model; its outputs those of each record, end to end."""
    outputs = {
        name: np.concatenate([r.output(name) for r in found.records]) for name in found.fit.spec.outputs
    }
    return Model(faults, found, outputs, found.cost, found.chi2_per_point, found.quality)


def _scanned(bounds: Fault, healthy: float, count: int) -> np.ndarray:
    """A candidate's values scanned: ``count`` across its bounds and its healthy value
    (so that the scan, and the fit from its best, never does worse than the healthy
    model the candidate contains)."""
    values = np.linspace(bounds.min, bounds.max, count)
    return np.union1d(values, [healthy]) if bounds.min <= healthy <= bounds.max else values


def _candidate(fit: Fit, measurement: Measurement, faults: tuple[str, ...], healthy: Model) -> Model:
    """A candidate: its faults' values scanned over a grid in one batch, the nuisances
    where the ``healthy`` model fitted them, then the nuisances and the faults fitted
    from the best. The candidate contains the healthy model (its faults at their healthy
    values, on the grid), so it starts no worse than the healthy model ended: the
    likelihood ratio compares nested optima, and a candidate that cannot fit the record
    has nothing to crawl towards."""
    spec = fit.spec
    fitted = healthy.fit.parameters if healthy.fit else {}
    nuisances = {key: fitted[key].value for key in spec.parameters if key in fitted}  # shared ones
    scan = _candidate_fit(fit, faults, nuisances)
    objective = objective_on(scan, measurement, sys.maxsize, held_out(fit, measurement).kept)
    axes = [_scanned(spec.faults[key], scan._value_of(key), spec.diagnosis.grid) for key in faults]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(faults), -1).T
    others = scan.start[: len(scan.keys) - len(faults)]
    candidates = np.hstack([np.repeat(others[None, :], len(grid), axis=0), grid])
    best = grid[int(np.argmin(objective.costs(candidates)))]
    starts = nuisances | dict(zip(faults, map(float, best)))
    return _fitted(faults, identify(_candidate_fit(fit, faults, starts), measurement=measurement))


# ------------------------------------------------------------------ the verdict
@dataclass(frozen=True, eq=False)
class Diagnosis:
    """A record's diagnosis: the ``verdict`` (one of ``VERDICTS``), the ``faults``
    found (each key, value, ci95 and the probability that it lies beyond its limit),
    the ``ambiguous`` sets of faults, whether the verdict's model is ``adequate`` and
    why not (``reasons``), the ``explanation`` of the verdict, the channel that would
    separate ambiguous faults (``separating``), every model fitted (``models``: the
    healthy one first) with its likelihood-ratio statistic against the healthy model
    (``statistics``) and its test's quantile (``quantiles``), the runs made and the wall
    time."""

    fit: Fit
    verdict: str
    faults: list[dict[str, Any]]
    ambiguous: list[list[str]]
    adequate: bool
    reasons: list[str]
    explanation: str
    separating: str
    models: list[Model]
    statistics: dict[str, float]
    quantiles: dict[str, float]
    scale: float
    record: Measurement
    evaluations: int
    wall_time: float

    @property
    def quality(self) -> Quality:
        """The quality of the verdict's model (:mod:`ehsa.health.quality`)."""
        return self._model.quality

    @property
    def _model(self) -> Model:
        """The model the verdict rests on: the fault's, else the best, else the healthy one."""
        if self.faults:
            keys = tuple(f["key"] for f in self.faults)
            return next(m for m in self.models if m.faults == keys)
        return min(self.models, key=lambda m: m.cost)

    def to_dict(self) -> dict[str, Any]:
        """What ``diagnosis.json`` holds."""
        from .. import __version__

        return {
            "verdict": self.verdict,
            "faults": self.faults,
            "ambiguous": self.ambiguous,
            "adequate": self.adequate,
            "reasons": self.reasons,
            "explanation": self.explanation,
            "separating": self.separating,
            "quality": {name: vars(q) for name, q in self.quality.outputs.items()},
            "warnings": self.quality.warnings,
            "scale": self.scale,
            "models": [
                {
                    "faults": list(m.faults),
                    "chi2_per_point": m.chi2_per_point,
                    "cost": m.cost,
                    "adequate": m.adequate,
                    "reasons": list(m.reasons),
                    "statistic": self.statistics.get(m.name),
                    "quantile": self.quantiles.get(m.name),
                    "parameters": {k: e.to_dict() for k, e in m.fit.parameters.items()} if m.fit else {},
                }
                for m in self.models
            ],
            "measurement": {"path": self.record.path, "sha256": self.record.digest},
            "records": [
                {"path": part.path, "sha256": part.digest}
                for part in (self.record.parts if isinstance(self.record, Measurements) else [self.record])
            ],
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
            "ehsa_version": __version__,
            "fit": self.fit.resolved(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON, an infinite or undefined number as ``null``."""
        return json.dumps(json_numbers(self.to_dict()), indent=1, allow_nan=False, default=str)

    def plot(self, path: str | Path | None = None):
        """Each output's residuals, in units of its σ, for the healthy model and the
        verdict's, and each model's χ²/N (a matplotlib Figure, saved to ``path`` when
        given, by its suffix)."""
        from ..plotting import plot_diagnosis, save_figure

        figure = plot_diagnosis(self, ADEQUATE_CHI2)
        if path is not None:
            save_figure(figure, path, self.header())
        return figure

    def header(self) -> str:
        """The provenance stamped into the figure."""
        from .. import __version__

        return f"ehsa {__version__} diagnosis of {self.record.path}: {self.verdict}"

    def report(self) -> str:
        """The diagnosis as Markdown: the verdict and why, the faults, every model."""
        return _report(self)

    def write(self, out: str | Path) -> dict[str, Path]:
        """``out/diagnosis.json``, ``out/diagnosis.png`` and ``out/report.md``, all whole
        or none, in a folder that belongs to this diagnosis."""
        from ..plotting import figure_writer

        out = Path(out)
        with result_folder(out, "diagnosis", OUTPUT_FILES, self.fit, self.record):
            writes = {
                out / "diagnosis.json": lambda tmp: tmp.write_text(self.to_json() + "\n", encoding="utf-8"),
                out / "diagnosis.png": figure_writer(self.plot(), self.header()),
                out / "report.md": lambda tmp: tmp.write_text(self.report(), encoding="utf-8"),
            }
            write_all_atomically(writes)
        return {path.name: path for path in writes}


#: The files :meth:`Diagnosis.write` makes; the first is put in place last.
OUTPUT_FILES = ("diagnosis.json", "diagnosis.png", "report.md")


def _report(found: Diagnosis) -> str:
    from .. import __version__

    lines = [
        "# Diagnosis",
        "",
        f"ehsa {__version__}; scenario `{found.fit.spec.scenario}`, record `{found.record.path}`, "
        f"{len(found.models) - 1} candidate models, {found.evaluations} runs in {found.wall_time:.1f} s.",
        "",
        f"**Verdict: {found.verdict}**: {found.explanation}.",
    ]
    if found.separating:
        lines += ["", f"To separate them: {found.separating}."]
    if found.faults:
        lines += ["", "| fault | value | 95 % interval | probability beyond its limit |", "|---|---|---|---|"]
        for f in found.faults:
            lines.append(
                f"| `{f['key']}` | {f['value']:.6g} | [{f['ci95'][0]:.6g}, {f['ci95'][1]:.6g}] | "
                f"{f['probability']:.3f} |"
            )
    lines += [
        "",
        f"The models (the noise widened by {found.scale:.4g}, the best model's χ²/N where above 1; "
        "Λ the likelihood ratio against the healthy model, significant above its quantile):",
        "",
        "| model | χ²/N | Λ | quantile | adequate |",
        "|---|---|---|---|---|",
    ]
    for m in found.models:
        statistic, quantile = found.statistics.get(m.name), found.quantiles.get(m.name)
        said = "yes" if m.adequate else "no: " + "; ".join(m.reasons)
        lines.append(
            f"| {m.name} | {m.chi2_per_point:.4g} | {'' if statistic is None else f'{statistic:.4g}'} | "
            f"{'' if quantile is None else f'{quantile:.3g}'} | {said} |"
        )
    lines += ["", "![diagnosis](diagnosis.png)", ""]
    return "\n".join(lines)


def diagnose(
    source: str | Path | Mapping[str, Any] | Fit,
    overrides: Mapping[str, Any] | None = None,
    measurement: Measurement | str | Path | None = None,
) -> Diagnosis:
    """Diagnose a record against a diagnosis file's candidate faults.

    Parameters
    ----------
    source : str, pathlib.Path, mapping or Fit
        The diagnosis file (see :mod:`ehsa.health.diagnosis`), its tables, or one
        loaded by :func:`load_diagnosis`.
    overrides : mapping, optional
        Dotted keys of the file or of the scenario, as for :func:`ehsa.load_fit`.
    measurement : Measurement, str, pathlib.Path or a list of them, optional
        Another record in place of the file's (read with its columns), or several
        records of the unit, diagnosed together (:mod:`ehsa.health.joint`).

    Returns
    -------
    Diagnosis
        The verdict, the faults found with their intervals and probabilities, or the
        ambiguous sets, and every model fitted.
    """
    began = time.perf_counter()
    fit = source if isinstance(source, Fit) and not overrides else load_diagnosis(source, overrides)
    if not isinstance(fit.spec, DiagnosisFile):
        raise ScenarioError("faults: missing (a diagnosis file names its candidate faults in [faults])")
    fit, measurement = records_of(fit, measurement)
    healthy = _healthy(fit, measurement)
    models = [healthy] + [_candidate(fit, measurement, group, healthy) for group in _groups(fit.spec)]
    return _verdict(fit, measurement, models, time.perf_counter() - began)


def _verdict(fit: Fit, measurement: Measurement, models: list[Model], wall_time: float) -> Diagnosis:
    spec = fit.spec
    healthy, candidates = models[0], models[1:]
    scale = max(1.0, min(m.chi2_per_point for m in models))
    level = spec.diagnosis.significance
    statistics = {m.name: (healthy.cost - m.cost) / scale for m in candidates}
    quantiles = {m.name: float(chi_squared.isf(level, len(m.faults))) for m in candidates}
    significant = [m for m in candidates if statistics[m.name] > quantiles[m.name]]
    evaluations = sum(m.fit.evaluations for m in models if m.fit is not None)
    common = {"models": models, "statistics": statistics, "quantiles": quantiles, "scale": scale}
    common |= {"record": measurement, "evaluations": evaluations, "wall_time": wall_time}

    def result(verdict, explanation, faults=(), ambiguous=(), model=None, separating=""):
        model = model or min(models, key=lambda m: m.cost)
        return Diagnosis(
            fit,
            verdict, list(faults), [list(a) for a in ambiguous], model.adequate, list(model.reasons),
            explanation, separating, **common,
        )  # fmt: skip

    if not any(m.adequate for m in models):
        best = min(models, key=lambda m: m.cost)
        return result(
            "unknown",
            f"no candidate makes the model adequate: the best, {best.name}, leaves χ²/N = "
            f"{best.chi2_per_point:.4g}; {_where_large(best, fit, measurement)}",
            model=best,
        )
    if not significant:
        if not healthy.adequate:
            return result(
                "unknown",
                f"the healthy model is not adequate and no candidate is: {'; '.join(healthy.reasons)}",
                model=healthy,
            )
        unclear = _unclear(fit, candidates)
        if unclear:
            return result(
                "inconclusive",
                "the record does not show " + "; ".join(unclear) + " well enough to tell",
                model=healthy,
            )
        return result("healthy", "no candidate improves on the healthy model beyond its limit", model=healthy)
    best = min(significant, key=lambda m: m.cost)
    rivals = [
        m for m in significant if m is not best and (m.cost - best.cost) / scale <= quantiles[best.name]
    ]
    group = [best, *rivals]
    if rivals and all(m.adequate and _within_limits(spec, m) for m in group):
        drifts = ", ".join(_drift(spec, m) for m in group)
        return result(
            "healthy",
            f"the record shows a slight drift, {drifts} (any of them), each within its limit",
            model=best,
        )
    if rivals:
        return result(
            "ambiguous",
            "the record is explained equally by " + ", ".join(m.name for m in group),
            ambiguous=[sorted({key for m in group for key in m.faults})],
            model=best,
            separating=_separating(group, fit),
        )
    if not best.adequate:
        return result(
            "unknown",
            f"the best candidate, {best.name}, improves on the healthy model but leaves χ²/N = "
            f"{best.chi2_per_point:.4g}: the fault is likely outside the list; "
            + _where_large(best, fit, measurement),
            model=best,
        )
    found = _found(spec, best)
    chances = [f["probability"] for f in found]
    if all(p >= CALL_PROBABILITY for p in chances):
        return result("fault", f"{best.name} explains the record, beyond its limit", faults=found, model=best)
    if _within_limits(spec, best):
        return result("healthy", f"the record shows {_drift(spec, best)}, within its limit", model=best)
    return result(
        "inconclusive",
        f"{best.name} explains the record, but too close to its limit to call "
        f"(probability beyond it {', '.join(f'{p:.2f}' for p in chances)})",
        model=best,
    )


def _found(spec: DiagnosisFile, model: Model) -> list[dict[str, Any]]:
    """A candidate's faults as found: each value, interval and probability beyond its limit."""
    return [_fault(spec, key, model.fit.parameters[key]) for key in model.faults]


def _within_limits(spec: DiagnosisFile, model: Model) -> bool:
    """Whether each of the candidate's faults lies within its limit with probability
    :data:`CALL_PROBABILITY` at least (a drift, not a fault)."""
    return all(f["probability"] <= 1 - CALL_PROBABILITY for f in _found(spec, model))


def _drift(spec: DiagnosisFile, model: Model) -> str:
    """The candidate's fitted faults, ``key = value``, for an explanation."""
    return " and ".join(f"{f['key']} = {f['value']:.4g}" for f in _found(spec, model))


def _fault(spec: DiagnosisFile, key: str, estimate) -> dict[str, Any]:
    """A found fault: its value, interval and the probability it lies beyond its limit."""
    from scipy.special import ndtr

    bounds = spec.faults[key]
    beyond = bounds.beyond(estimate.value)
    probability = float(ndtr(beyond / estimate.std)) if 0 < estimate.std < math.inf else float(beyond > 0)
    return {"key": key, "value": estimate.value, "ci95": list(estimate.ci95), "probability": probability}


def _unclear(fit: Fit, candidates: list[Model]) -> list[str]:
    """The single candidates whose fitted interval reaches their limit (the record does
    not tell them from it)."""
    unclear = []
    for model in candidates:
        if len(model.faults) != 1 or model.fit is None:
            continue
        key = model.faults[0]
        estimate, bounds = model.fit.parameters[key], fit.spec.faults[key]
        low, high = estimate.ci95
        if (
            not (estimate.identifiable and math.isfinite(low) and math.isfinite(high))
            or low <= bounds.limit <= high
        ):
            unclear.append(
                f"{key} (its 95 % interval [{low:.4g}, {high:.4g}] reaches its limit {bounds.limit:g})"
            )
    return unclear


def _separating(group: list[Model], fit: Fit) -> str:
    """The channel not recorded on which the ambiguous models' fitted runs differ most,
    relative to its range in them."""
    from ..simulation import simulate

    recorded = set(fit.spec.outputs) | {fit.spec.inputs.command, fit.spec.inputs.load}
    results = [simulate(m.fit.scenario) for m in group if m.fit is not None]
    spreads = {}
    for name in ("xs", "dxj", "p1", "p2", "qj", "cor", "xj", "p12"):
        if name in recorded or len(results) < 2 or any(name not in r.channels for r in results):
            continue
        runs = np.array([group[0].fit.record.sampled(r, [name])[name] for r in results])
        span = np.ptp(runs)
        if span > 0:
            spreads[name] = float(np.max(np.ptp(runs, axis=0)) / span)
    if not spreads:
        return ""
    name = max(spreads, key=spreads.get)
    unit = TRACES[name][0] if name in TRACES else "SI"
    return (
        f"a record of {name} [{unit}] would separate them: their fitted models differ there by up "
        f"to {spreads[name]:.0%} of its range"
    )


def _where_large(model: Model, fit: Fit, measurement: Measurement) -> str:
    """Where the model's residuals are largest: the output and the time."""
    worst, at, size = "", 0, 0.0
    for name, sigma in fit.spec.outputs.items():
        r = np.abs(model.outputs[name] - measurement[name]) / sigma
        k = int(np.argmax(r))
        if r[k] > size:
            worst, at, size = name, k, float(r[k])
    if isinstance(measurement, Measurements):
        part, when = measurement.locate(at)
        place = f" of {part.path!r}"
    else:
        when, place = float(measurement.t[at] - measurement.t[0]), ""
    return f"its residuals are largest in {worst}, {size:.3g}σ at t = {when:.4g} s{place}"
