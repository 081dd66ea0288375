"""Fleets: one fit file over many records, a row per record, resumable like a sweep, on
local cores or a Dask cluster."""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .fitfile import Fit, load_fit
from .identification import FLEET_MANIFEST, identify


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
        types.update(adequate="bool_", reasons="string")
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
                from ..simulation import run_failure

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
                adequate=found.quality.adequate,
                reasons="; ".join(found.quality.reasons),
            )
            rows.append(row)
        return rows, None


@dataclass(frozen=True, eq=False)
class DiagnosisFleet(Fleet):
    """The diagnosis of every record of a list with one diagnosis file, one row each in
    ``diagnosed.parquet``: the verdict, its explanation, the faults found and the
    ambiguous sets (keys joined by ``, ``, sets by ``; ``), and each candidate's fitted
    value and probability of lying beyond its limit."""

    table_name = "diagnosed.parquet"
    fewer_runs = "diagnose fewer records"

    @cached_property
    def column_types(self) -> dict[str, str]:
        types = {"run": "int64", "file": "string", "status": "string", "message": "string"}
        types.update(
            verdict="string", explanation="string", adequate="bool_", faults="string", ambiguous="string"
        )
        for key in self.fit.spec.faults:
            types.update({f"{key}.value": "float64", f"{key}.probability": "float64"})
        types.update(evaluations="int64")
        return types

    def run_chunk(self, runs: range) -> tuple[list[dict[str, Any]], None]:
        """A row per record: its diagnosis, or why it could not be made."""
        from .diagnosis import _fault, diagnose

        rows = []
        for run in runs:
            row: dict[str, Any] = dict.fromkeys(self.column_types)
            row.update(run=run, file=self.files[run])
            try:
                found = diagnose(self.fit, measurement=self.files[run])
            except ScenarioError as error:
                row.update(status="invalid", message=str(error))
                rows.append(row)
                continue
            except Exception as error:  # one record's unforeseen failure must not stop the fleet
                from ..simulation import run_failure

                row.update(status="failed", message=str(run_failure(error)))
                rows.append(row)
                continue
            for model in found.models:
                if len(model.faults) == 1 and model.fit is not None:
                    (key,) = model.faults
                    fault = _fault(self.fit.spec, key, model.fit.parameters[key])
                    row.update({f"{key}.value": fault["value"], f"{key}.probability": fault["probability"]})
            row.update(
                status="ok",
                message="",
                verdict=found.verdict,
                explanation=found.explanation,
                adequate=found.adequate,
                faults=", ".join(f["key"] for f in found.faults),
                ambiguous="; ".join(", ".join(group) for group in found.ambiguous),
                evaluations=found.evaluations,
            )
            rows.append(row)
        return rows, None


def fleet(
    source: str | Path | Mapping[str, Any],
    measurements: str | Sequence[str | Path],
    overrides: Mapping[str, Any] | None = None,
    diagnose: bool = False,
) -> Fleet:
    """The fleet of the records ``measurements`` (a glob pattern such as
    ``"records/*.csv"``, or a list of paths) under the fit file ``source`` (or, with
    ``diagnose``, the diagnosis file: a ``DiagnosisFleet``)."""
    import glob
    import hashlib

    if diagnose:
        from .diagnosis import load_diagnosis

        fit = load_diagnosis(source, overrides)
    else:
        fit = load_fit(source, overrides)
    if fit.record_count > 1:
        raise ScenarioError(
            f"measurement: a list of {fit.record_count} records, fitted together; a fleet fits each of its "
            "records alone: give the fit file one record, or none",
            "measurements",
        )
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
    job = DiagnosisFleet if diagnose else Fleet
    return job(fit, tuple(str(Path(f).resolve()) for f in files), tuple(digests))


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

    from ..jobs import CLUSTER_TIMEOUT, run_job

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
