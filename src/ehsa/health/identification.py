"""Identification: the model's parameters fitted to a measured record, with honest
uncertainty, and a diagnosis from them.

A fit file (TOML) names the ``scenario`` (a preset or a file) and the ``measurement``
(relative paths start at the fit file's folder), how the file's ``[columns]`` map to
ehsa's channels, the ``[inputs]`` that drive the model (``command``, and ``load`` when
recorded: their measured channels replace the scenario's ``[command]`` and ``[load]``,
whose keys can then be neither fitted nor overridden), the ``[outputs]`` compared, each
with its noise σ [SI], the ``[parameters]`` to fit (dotted scenario keys with ``min``,
``max`` and an optional ``start``), the ``[optimizer]`` and optional ``[thresholds]``
for the diagnosis; an ``[overrides]`` table sets scenario keys for every run; an optional
``[validation]`` holds out a window of the record (not fitted) or names a second record,
on which :mod:`ehsa.health.quality` judges the fitted model (``quality``: adequate or not,
and why).

The cost is ``χ² = Σ ((model − measured)/σ)²`` over every output at every measured
time. ``method = "global"``: differential evolution over the bounds (scipy's, one
generation per batch-core call) until its population has shrunk to
:data:`~ehsa.health.optimizers.GLOBAL_XTOL` of the bounds, then a local polish kept only where it lowers the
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
relative std exceeds :data:`~ehsa.health.uncertainty.RELATIVE_STD_LIMIT`, when its correlation with another
exceeds :data:`~ehsa.health.uncertainty.CORRELATION_LIMIT`, when its interval spans its bounds, or when the
outputs do not depend on it (its std is then infinite, ``null`` in ``fit.json``). Each
threshold's verdict is ``fault`` or ``healthy`` only for an identifiable parameter,
``inconclusive`` (with the reason) otherwise.
"""

import json
import math
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import LOCK, locked_folder, remove_temporaries, write_all_atomically
from ..errors import ScenarioError
from ..measurement import Measurement, Measurements
from ..records import Record, on_record
from ..result import Result
from ..scenario import Scenario
from .fitfile import Fit, final_runs, load_fit
from .intervals import Intervals, fit_intervals, noise_scale, step_errors, widened
from .joint import RecordFit, horizon_stages, objective_on, parts_of, pooled_rms, record_fits, records_of
from .objective import FAILED_COST, Objective
from .optimizers import JUMP_LIMIT, PROBE_STEPS, _Optimum, grown, jacobian, probe
from .quality import Quality, assess, held_out, quality_lines
from .thresholds import diagnosis
from .uncertainty import Estimate, correlation, covariance, estimates

#: χ²/N above this: the model does not follow the record, or the minimum is false.
CHI2_LIMIT = 2.0


# ----------------------------------------------------------------- the result
@dataclass(frozen=True, eq=False)
class Identification:
    """A finished fit: ``parameters`` (each an :class:`Estimate`), their
    ``covariance`` and ``correlation`` (in the order of the fit file), the cost
    ``χ²`` and ``χ²/N``, the RMS error per output [SI], the run count and wall time, the
    verdict (``converged``, and ``message`` saying why not), why the optimizer stopped
    (``stopped``), the ``diagnosis``, the identified ``scenario`` and its run ``result``
    (with ``start_result``, the run from where the optimizer started); of a fit of
    several records, ``record``, ``scenario`` and the runs are the first record's, and
    ``records`` holds each record's fit (:class:`~ehsa.health.joint.RecordFit`); its
    ``quality`` (:mod:`ehsa.health.quality`) says whether the model is adequate, and why not."""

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
    records: tuple[RecordFit, ...]
    quality: Quality
    intervals: Intervals | None = None

    def output(self, name: str, start: bool = False) -> np.ndarray:
        """The output ``name`` as the (first) record's sensor reads it at the measured
        times: the fitted run plus the sensor's fitted offset (``start``: the start's run
        and offset)."""
        return self.records[0].output(name, start)

    @property
    def measurement(self) -> Measurement:
        """What was fitted: the record, or the records as one ``Measurements``."""
        parts = [fit.record.measurement for fit in self.records]
        return parts[0] if len(parts) == 1 else Measurements.of(parts)

    def to_dict(self) -> dict[str, Any]:
        """What ``fit.json`` holds."""
        from .. import __version__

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
            "quality": self.quality.to_dict(),
            **({"intervals": self.intervals.to_dict()} if self.intervals else {}),
            "measurement": {"path": self.measurement.path, "sha256": self.measurement.digest},
            "records": [
                {"path": r.record.measurement.path, "sha256": r.record.measurement.digest, "rms": r.rms}
                for r in self.records
            ],
            "ehsa_version": __version__,
            "fit": self.fit.resolved(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON, an infinite or undefined number as ``null``."""
        return json.dumps(json_numbers(self.to_dict()), indent=1, allow_nan=False, default=str)

    def plot(self, path: str | Path | None = None):
        """Measured, start and fitted responses of each output and the fit's residuals
        (a matplotlib Figure, saved to ``path`` when given, by its suffix)."""
        from ..plotting import plot_identification, save_figure

        figure = plot_identification(self)
        if path is not None:
            save_figure(figure, path, self.result.header())
        return figure

    def identified_toml(self) -> tuple[str, dict[str, np.ndarray]]:
        """The identified scenario as TOML whose signals read ``command.csv`` (and
        ``load.csv``) beside it, and those tables (time, value)."""
        import tomli_w

        from .. import __version__

        tables = self.scenario.to_dict()
        signals = {}
        for name in ("command", "load"):
            signal = getattr(self.scenario, name)
            if signal.kind == "table":
                times, values = signal.data()
                signals[f"{name}.csv"] = np.column_stack([times, values])
                tables[name] = {"kind": "table", "file": f"{name}.csv"}
        header = (
            f"# The scenario identified by ehsa {__version__} from {self.measurement.path}\n"
            f"# (fit file of scenario {self.fit.spec.scenario!r}); ehsa run reproduces the fit"
            f"{' of the first record' if len(self.records) > 1 else ''}.\n"
        )
        return header + tomli_w.dumps(tables), signals

    def report(self) -> str:
        """The fit as Markdown: the verdict, the parameters, the errors, the diagnosis."""
        return _report(self)

    def write(self, out: str | Path) -> dict[str, Path]:
        """``out/fit.json``, ``out/identified.toml`` (with its signal tables),
        ``out/fit.png`` and ``out/report.md``, all whole or none, in a folder that
        belongs to this fit (``identification_folder``)."""
        from ..plotting import figure_writer

        out = Path(out)
        with identification_folder(out, self.fit, self.measurement):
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


def json_numbers(value: Any) -> Any:
    """``value`` with every infinite or NaN float as None: JSON has no such numbers."""
    if isinstance(value, dict):
        return {key: json_numbers(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_numbers(item) for item in value]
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
    from .. import __version__

    lines = [
        "# Identification",
        "",
        f"ehsa {__version__}; scenario `{fit.fit.spec.scenario}`, record `{fit.measurement.path}` "
        f"({fit.points} points), method `{fit.fit.spec.optimizer.method}`, {fit.evaluations} runs in "
        f"{fit.wall_time:.1f} s.",
        "",
        _verdict(fit) + f" χ²/N = {fit.chi2_per_point:.4g}: " + _chi2_meaning(fit.chi2_per_point),
    ]
    lines += [
        "",
        "| parameter | value | std | 95 % interval | 95 % interval, linearised (fast estimate) | start "
        "| bounds | identifiable |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, e in fit.parameters.items():
        verdict = "yes" if e.identifiable else f"no: {e.reason}"
        lines.append(
            f"| `{key}` | {e.value:.6g} | {e.std:.3g} | [{e.ci95[0]:.6g}, {e.ci95[1]:.6g}] ({e.interval}) | "
            f"[{e.ci95_linear[0]:.6g}, {e.ci95_linear[1]:.6g}] | {e.start:.6g} | [{e.min:.6g}, {e.max:.6g}] "
            f"| {verdict} |"
        )
    lines += ["", fit.intervals.describe()] if fit.intervals else []
    stepped = [f"`{key}` ± {e.step_error:.3g}" for key, e in fit.parameters.items() if e.step_error > 0]
    if stepped:
        said = "Each 95 % interval includes the error of the model's step (from a run at half the step): "
        lines += ["", said + ", ".join(stepped) + "."]
    lines += ["", *quality_lines(fit.quality, fit.fit.spec.outputs)]
    if len(fit.records) > 1:
        lines += ["", "| record | " + " | ".join(f"RMS `{name}`" for name in fit.rms) + " |"]
        lines += ["|---" * (len(fit.rms) + 1) + "|"]
        lines += [
            f"| {k} `{r.record.measurement.path}` | " + " | ".join(f"{v:.3g}" for v in r.rms.values()) + " |"
            for k, r in enumerate(fit.records, 1)
        ]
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
        The fit file (its keys: the fit-file reference), its tables, or a loaded :class:`Fit`.
    overrides : mapping, optional
        Dotted keys of the fit file or of the scenario (:func:`load_fit`).
    measurement : Measurement, str, pathlib.Path or a list of them, optional
        Another record in place of the fit file's (read with its columns), or several
        records of the unit, fitted together (:mod:`ehsa.health.joint`).

    Returns
    -------
    Identification
        The estimates with their intervals, the verdict, the diagnosis, the identified
        scenario and its run.
    """
    began = time.perf_counter()
    fit = source if isinstance(source, Fit) and not overrides else load_fit(source, overrides)
    fit, measurement = records_of(fit, measurement)
    spec = fit.spec
    held = held_out(fit, measurement)
    objective = objective_on(fit, measurement, spec.optimizer.max_evaluations, held.kept)
    lower, upper, start = fit.lower, fit.upper, np.clip(fit.start, fit.lower, fit.upper)
    share = objective.budget - final_runs(len(start))
    leading = [
        leading_records(fit, part.record.measurement, part.record, part.kept) for part in parts_of(objective)
    ]
    stages = horizon_stages(objective, leading)
    optimum = grown(stages, objective, fit, start, share)
    if not optimum.cost < FAILED_COST:
        raise ScenarioError(f"identify: no candidate has a finite χ²: {objective.why_unfit()}")
    fitted, started = objective.results(np.array([optimum.x, start]))
    r0 = objective.weighted(fitted, optimum.x)
    cost = float(np.sum(r0**2))
    J, jumps = jacobian(objective, optimum.x, r0, lower, upper)
    problems = _problems(objective, fit, optimum, cost, jumps)
    noise = noise_scale(
        dict(objective.by_output(r0)), dict(spec.outputs), len(fit.keys), spec.intervals.correlation
    )
    C = covariance(J, cost, objective.points, upper - lower, noise.inflation)
    found = estimates(fit.keys, optimum.x, start, lower, upper, C, J, jumps, not problems)
    found, made = fit_intervals(fit, objective, found, optimum.x, r0, J, noise, not problems)
    if spec.intervals.step_check:
        found = widened(found, step_errors(objective, optimum.x, r0, J, upper - lower))
    records = record_fits(objective, fitted, started, optimum.x, start)
    quality = assess(objective, records, optimum.x, problems, held)
    return Identification(
        fit,
        records[0].record,
        found,
        C,
        correlation(C),
        cost,
        cost / objective.points,
        objective.points,
        pooled_rms(records),
        objective.evaluations,
        time.perf_counter() - began,
        not problems,
        "; ".join(problems),
        optimum.message,
        diagnosis(fit, found),
        objective.scenario(optimum.x),
        records[0].result,
        records[0].start_result,
        records=records,
        quality=quality,
        intervals=made,
    )


#: The fewest samples a leading part of a record spans in a growing horizon.
HORIZON_SAMPLES = 50


def leading_records(
    fit: Fit, measurement: Measurement, record: Record, kept: np.ndarray | None = None
) -> list[Record]:
    """The record's leading parts a growing horizon fits first (shortest first): its
    first ``1/2^k`` for ``k = horizons − 1 … 1`` (``[optimizer] horizons``), each of at
    least :data:`HORIZON_SAMPLES` samples fitted (among those ``kept``: a held-out
    window's are not), driven as the whole record is."""
    inputs, t = fit.spec.inputs, measurement.t
    parts = []
    for k in range(fit.spec.optimizer.horizons - 1, 0, -1):
        end = t[0] + (t[-1] - t[0]) / 2**k
        count = int(np.searchsorted(t, end, side="right"))
        fitted = count if kept is None else int(np.count_nonzero(kept[:count]))
        if fitted < HORIZON_SAMPLES or count >= t.size:
            continue
        head = Measurement(
            measurement.path, t[:count], {name: v[:count] for name, v in measurement.channels.items()},
            measurement.columns,
        )  # fmt: skip
        parts.append(on_record(record.scenario, head, inputs.command, inputs.load, inputs.hold, inputs.delay))
    return parts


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


#: The file of a fleet's folder that records the fleet (an identification refuses it).
FLEET_MANIFEST = "fleet.json"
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
    with result_folder(out, "identification", OUTPUT_FILES, fit, measurement) as folder:
        yield folder


@contextmanager
def result_folder(
    out: str | Path, noun: str, files: tuple[str, ...], fit: Fit, measurement: Measurement
) -> Iterator[Path]:
    """Hold ``out`` for the ``noun`` (an identification, a diagnosis) of ``measurement``
    under ``fit``, whose results are ``files`` (the first, a JSON holding ``fit`` and
    ``measurement``, put in place last): as :func:`identification_folder` says."""
    out = Path(out)
    with locked_folder(out, noun):
        _claim(out, noun, files, fit, measurement)
        yield out


def _claim(out: Path, noun: str, files: tuple[str, ...], fit: Fit, measurement: Measurement) -> None:
    if (out / FLEET_MANIFEST).exists():
        raise ScenarioError(f"out = {str(out)!r}: holds a fleet's results; choose another folder", "out")
    marker = files[0]
    interrupted = remove_temporaries(out, *files)
    previous = out / marker
    if not previous.exists():
        if marker in interrupted:  # a write killed before its last file: none is a result
            for name in files:
                (out / name).unlink(missing_ok=True)
        others = sorted(p.name for p in out.iterdir() if p.name != LOCK)
        if others:
            raise ScenarioError(
                f"out = {str(out)!r}: not empty and not an {noun}'s folder (it holds "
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
            f"out = {str(out)!r}: holds another {noun}'s results (its {marker} is of "
            "another fit file or record); choose another folder",
            "out",
        )
