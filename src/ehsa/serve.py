"""``ehsa serve``: the explorer, a local web application over the model and its results.

A standard-library HTTP server (:class:`http.server.ThreadingHTTPServer`) answers a
small JSON API, and one page (``serve_static/``: HTML, a script that draws its own SVG
plots, a style sheet) calls it. Nothing comes from a CDN and nothing is installed for
it: the page works offline, and the server adds no dependency to ehsa.

The API, every answer JSON unless said otherwise::

    GET  /api/start                  presets, scenario files and result folders, limits
    POST /api/scenario               {source, overrides} → the controls, from the schema
    POST /api/shape                  {source, overrides, table, kind} → a new signal shape's
                                     controls, each with a starting value
    POST /api/run                    {source, overrides, models} → traces and metrics
    POST /api/download/toml | csv    the resolved scenario (TOML), the traces (CSV)
    GET  /api/sweep?path=            a sweep folder's runs table, its axes and units
    GET  /api/sweep/traces?path=&run=  one run's kept traces
    GET  /api/fit?path=              an identification's fit.json
    GET  /api/diagnosis?path=        a diagnosis's diagnosis.json
    GET  /api/image?path=            a PNG of a result folder

A ``source`` is ``{"preset": NAME}``, ``{"file": PATH}`` or ``{"toml": TEXT}`` (a file
the page uploads); ``overrides`` are ``{dotted key: text}``, each text read as a command-line
override (:func:`ehsa.scenario.parse_override`), so a bad value gets the CLI's message. Every
path the page names, and every tabulated signal's ``file`` in what it loads, must lie
under the folder the server was started for; bodies, result tables and runs are bounded
(:data:`LIMITS`), so a page cannot exhaust the machine. A request the server refuses gets
one line and a 4xx status; a client that leaves before its answer is no error.
"""

import ipaddress
import json
import math
import os
import socket
import sys
import tempfile
import threading
import time
import tomllib
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from .blocks import FRICTION_LAWS
from .errors import ScenarioError
from .metrics import METRICS
from .result import TRACES
from .scenario import key_unit, load_scenario, parse_override, presets, read_layer, scenario_from_layer
from .scenario.describe import key_infos, plain_text, scenario_tables, shape_keys, shape_models
from .scenario.keys import SHAPED_TABLES
from .scenario.kinds import SCENARIO_KINDS
from .scenario.tables import STEPPED_METHODS
from .simulation import simulate

#: Bounds on what one request may ask for.
LIMITS = {
    "body_bytes": 1 << 20,  # a request body (an uploaded scenario, the overrides)
    "steps": 10_000_000,  # integration steps of one run (≈ 0.3 s of the core)
    "rows": 100_000,  # output rows of one run sent to the page
    "models": 6,  # friction models overlaid at once
    "table_rows": 200_000,  # rows of a sweep's runs table
    "folders": 200,  # result folders and scenario files listed
}

#: The longest pause [s] within a request body: a body shorter than its Content-Length is
#: refused once nothing more arrives for this long, not when the connection times out.
BODY_PAUSE = 5.0

#: Folders the listing does not enter (besides hidden ones and those starting with "_").
SKIPPED = {"node_modules", "venv", "env", "site-packages", "parts", "trace-parts"}

STATIC = resources.files("ehsa") / "serve_static"
STATIC_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}

#: The panels of each scenario kind: title, unit, scale from SI, channels.
PANELS = {
    "ehsa": [
        ("position", "mm", 1e3, ["com", "xj"]),
        ("velocity", "mm/s", 1e3, ["dxj"]),
        ("spool", "mm", 1e3, ["xs"]),
        ("pressure", "MPa", 1e-6, ["p12", "p1", "p2"]),
        ("forces", "N", 1.0, ["fatt", "ff", "fr"]),
    ],
    "mechanism": [
        ("position", "mm", 1e3, ["x"]),
        ("velocity", "mm/s", 1e3, ["v"]),
        ("forces", "N", 1.0, ["force", "fatt", "ff"]),
    ],
}


class Refused(ScenarioError):
    """A request the explorer will not serve: one line why, and its HTTP status."""

    def __init__(self, message: str, status: HTTPStatus = HTTPStatus.BAD_REQUEST):
        super().__init__(message)
        self.status = status


@dataclass
class Explorer:
    """What the server knows: the folder it serves and the scenario it opened with."""

    root: Path
    start: dict = field(default_factory=lambda: {"preset": "pcomg2"})
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self):
        self.root = Path(self.root).resolve()

    # -- paths -------------------------------------------------------------------------

    def confined(self, name: Any, base: Path | None = None, what: str = "path") -> Path:
        """``name`` resolved from ``base`` (default: the root), refused unless it lies
        under the root."""
        if not isinstance(name, str) or not name or "\0" in name:
            raise Refused(f"{what} = {name!r}: expected a file name under the served folder")
        path = Path(name)
        resolved = _resolved(path if path.is_absolute() else (base or self.root) / path, name, what)
        if not resolved.is_relative_to(self.root):
            raise Refused(
                f"{what} = {name!r}: outside the folder this explorer serves ({self.root}), "
                "only files under it can be opened",
                HTTPStatus.FORBIDDEN,
            )
        return resolved

    def listing(self) -> dict:
        """Scenario files and result folders under the root: a walk that skips hidden,
        cache and environment folders and stops at :data:`LIMITS` ``folders`` of each."""
        found: dict[str, list[str]] = {"files": [], "sweeps": [], "fits": [], "diagnoses": []}
        for folder, subfolders, files in os.walk(self.root):
            subfolders[:] = sorted(d for d in subfolders if not d.startswith((".", "_")) and d not in SKIPPED)
            here = Path(folder)
            where = here.relative_to(self.root).as_posix()
            if "runs.parquet" in files:
                found["sweeps"].append(where)
            if "fit.json" in files:
                found["fits"].append(where)
            if "diagnosis.json" in files:
                found["diagnoses"].append(where)
            for name in sorted(f for f in files if f.endswith(".toml") and f != "pyproject.toml"):
                if _is_scenario_file(here / name, self.root):
                    found["files"].append((here / name).relative_to(self.root).as_posix())
            if any(len(v) >= LIMITS["folders"] for v in found.values()):
                break
        return {k: v[: LIMITS["folders"]] for k, v in found.items()}

    # -- scenarios -----------------------------------------------------------------------

    def overrides(self, given: Any, base: Path) -> dict[str, Any]:
        """The page's ``{key: text}`` read as a command-line override is; a tabulated
        signal's ``file`` confined to the root, from ``base``, and made absolute."""
        if given is None:
            return {}
        if not isinstance(given, Mapping):
            raise Refused(f"overrides = {given!r}: expected a table of dotted keys and values")
        values = {}
        for key, text in given.items():
            if not isinstance(text, (str, int, float, bool)):
                raise Refused(f"{key} = {text!r}: expected the value as text, as the command line takes it")
            name, value = parse_override(f"{key}={text}")
            values[name] = str(self.confined(value, base, name)) if name.endswith(".file") else value
        return values

    def scenario(self, source: Any, overrides: Any = None):
        """The scenario a page names (``{"preset": NAME}``, ``{"file": PATH}`` under the
        root, or ``{"toml": TEXT}``), every tabulated signal's file confined to the root."""
        if not isinstance(source, Mapping) or len(source) != 1:
            raise Refused(f"source = {source!r}: expected {{'preset': …}}, {{'file': …}} or {{'toml': …}}")
        ((how, what),) = source.items()
        if how == "preset":
            if what not in presets():
                raise Refused(f"preset = {what!r}: not a preset ({', '.join(presets())})")
            return load_scenario(what, self.overrides(overrides, self.root))
        if how == "file":
            path = self.confined(what, what="file")
            base, layer = path.parent, read_layer(self._text(path, what), what)
        elif how == "toml":
            if not isinstance(what, str):
                raise Refused("toml: expected the scenario file's text")
            base, layer = self.root, read_layer(what, "the uploaded scenario")  # its files start at the root
        else:
            raise Refused(f"source: unknown kind {how!r} (preset, file or toml)")
        for name in SHAPED_TABLES:
            table = layer.get(name)
            if isinstance(table, dict) and "file" in table:
                table["file"] = str(self.confined(table["file"], base, f"{name}.file"))
        return scenario_from_layer(
            layer, self.overrides(overrides, base), str(what) if how == "file" else "uploaded"
        )

    def _text(self, path: Path, name: str) -> str:
        if not path.is_file():
            raise Refused(
                f"scenario {name!r}: neither a preset ({', '.join(presets())}) nor a TOML file "
                f"under {self.root}",
                HTTPStatus.NOT_FOUND,
            )
        if path.stat().st_size > LIMITS["body_bytes"]:
            raise Refused(f"scenario {name!r}: larger than {LIMITS['body_bytes']} bytes")
        try:
            return path.read_text(encoding="utf-8")
        except UnicodeDecodeError as error:
            raise Refused(f"scenario {name!r}: not UTF-8 text ({error})") from None
        except OSError as error:
            raise Refused(f"scenario {name!r}: cannot be read ({error.strerror})") from None

    def controls(self, scenario) -> dict:
        """The page's controls: every key of the scenario's tables, from the schema."""
        kind = scenario.kind
        tables = []
        infos = key_infos(kind, scenario=scenario)
        for name, model in scenario_tables(kind, scenario).items():
            keys = [_control(info) for info in infos if info.key.split(".")[0] == name]
            tables.append({"name": name, "doc": _summary(model), "keys": keys})
        return {"kind": kind, "tables": tables}

    def shape(self, body: Mapping) -> dict:
        """The controls of the signal ``table`` of the page's scenario in a new shape
        ``kind``, each with its starting value (:func:`starting_values`)."""
        table, kind = body.get("table"), body.get("kind")
        scenario = self.scenario(body.get("source"), body.get("overrides"))
        if table not in SHAPED_TABLES or table not in type(scenario).model_fields:
            tables = [t for t in SHAPED_TABLES if t in type(scenario).model_fields]
            raise Refused(f"table = {table!r}: not a signal table of this scenario ({', '.join(tables)})")
        infos = shape_keys(table, kind)  # a kind that is no shape stops here, in one line
        values = starting_values(getattr(scenario, table), kind, scenario.solver.duration)
        return {
            "doc": _summary(shape_models()[kind]),
            "keys": [_control(info, values.get(info.key.partition(".")[2], info.default)) for info in infos],
        }

    # -- runs ----------------------------------------------------------------------------

    def run(self, body: Mapping) -> dict:
        """Simulate the page's scenario (and each friction model to overlay)."""
        scenario = self.runnable(self.scenario(body.get("source"), body.get("overrides")))
        models = body.get("models", [])
        if not isinstance(models, list) or len(models) > LIMITS["models"]:
            raise Refused(
                f"models = {str(models)[:80]}: a list of at most {LIMITS['models']} friction models"
            )
        for model in models:
            if not isinstance(model, str) or model not in FRICTION_LAWS:
                raise Refused(f"models: {model!r} is not a friction model ({', '.join(FRICTION_LAWS)})")
        others = [m for m in dict.fromkeys(models) if m != scenario.friction.model]
        variants = [scenario] + [scenario.updated({"friction.model": m}) for m in others]
        self._check_size(scenario, len(variants))
        with self.lock:  # one run at a time: the memory of one job
            began = time.perf_counter()
            results = [simulate(s) for s in variants]
            elapsed = time.perf_counter() - began
        main = results[0]
        zoom_start = main.rest_phase_start
        return {
            "kind": scenario.kind,
            "panels": [
                {"title": t, "unit": u, "scale": k, "channels": [c for c in cs if c in main.channels]}
                for t, u, k, cs in PANELS[scenario.kind]
            ],
            "runs": [_run_payload(r) for r in results],
            "metric_info": {
                name: {"unit": METRICS[name].unit, "description": METRICS[name].description}
                for name in main.metrics
            },
            "zoom_start": zoom_start,
            "seconds": elapsed,
            "toml": scenario.to_toml(),
        }

    @staticmethod
    def runnable(scenario):
        """``scenario``, unless its method's cost cannot be bounded before the run: the
        event-located reference takes as long as its events make it."""
        if not scenario.solver.chosen.stepped:
            raise Refused(
                f"solver.method = {scenario.solver.method!r}: the explorer runs the fixed-step "
                f"methods ({', '.join(STEPPED_METHODS)}), ehsa run takes the event-located reference"
            )
        return scenario

    def _check_size(self, scenario, runs: int = 1) -> None:
        """Refuse a request of ``runs`` runs of ``scenario`` beyond :data:`LIMITS`."""
        steps, every = scenario.solver.steps, scenario.solver.output_every
        rows = steps // every + 2
        overlaid = f" ({runs} runs overlaid)" if runs > 1 else ""
        if steps * runs > LIMITS["steps"]:
            raise Refused(
                f"solver.duration = {scenario.solver.duration:g}: {steps * runs} steps of dt = "
                f"{scenario.solver.dt:g} s{overlaid}, the explorer runs at most {LIMITS['steps']} "
                "a change (ehsa run takes longer runs)"
            )
        if rows * runs > LIMITS["rows"]:
            raise Refused(
                f"solver.output_dt = {scenario.solver.output_dt:g}: {rows * runs} output rows{overlaid}, "
                f"the explorer draws at most {LIMITS['rows']} (a larger output_dt keeps fewer)"
            )

    def download(self, what: str, body: Mapping) -> tuple[str, bytes]:
        """The resolved scenario as TOML, or its run's traces as CSV."""
        scenario = self.scenario(body.get("source"), body.get("overrides"))
        if what == "toml":
            return "application/toml", scenario.to_toml().encode()
        self._check_size(self.runnable(scenario))
        with self.lock:
            result = simulate(scenario)
        with tempfile.TemporaryDirectory() as folder:  # the CSV that ehsa run writes
            return "text/csv", result.to_csv(Path(folder) / "traces.csv").read_bytes()

    # -- results -------------------------------------------------------------------------

    def result_file(self, path: str, name: str, missing: str) -> tuple[Path, Path]:
        """The result folder at ``path`` and its file ``name``, both confined to the
        root; ``missing`` says what the folder is not without that file."""
        folder = self.confined(path, what="path")
        file = self.confined(str(folder / name), what="path")
        if not file.is_file():
            raise Refused(f"path = {path!r}: {missing} (no {name})")
        return folder, file

    def inside(self, path: Path) -> Path | None:
        """``path`` resolved, if it is a file under the root; else None."""
        try:
            file = self.confined(str(path))
        except Refused:
            return None
        return file if file.is_file() else None

    def sweep(self, path: str) -> dict:
        """A sweep folder's runs table, its swept parameters and grid axes, and the unit
        of each metric, parameter and trace."""
        import pyarrow.parquet as pq

        folder, table_path = self.result_file(path, "runs.parquet", "not a sweep folder")
        with _readable(path, "runs.parquet"):
            rows = pq.ParquetFile(table_path).metadata.num_rows
            if rows > LIMITS["table_rows"]:
                raise Refused(
                    f"path = {path!r}: {rows} runs, the explorer shows at most {LIMITS['table_rows']}"
                )
            table = pq.read_table(table_path).to_pydict()
        if not {"run", "status"} <= set(table):
            raise Refused(f"path = {path!r}: its runs.parquet is not a sweep's run table (no run and status)")
        parameters, kind = self._manifest(folder, path)
        axes = [k for k, v in parameters.items() if isinstance(v, list)]
        metrics = [c for c in table if c not in {"run", "seed", "status", "message", *parameters}]
        units = {name: unit for name, (unit, _) in TRACES.items()}
        units.update({name: _unit(kind, name) for name in [*metrics, *parameters]})
        return {
            "path": path,
            "columns": {k: [_cell(path, k, v) for v in vs] for k, vs in table.items()},
            "parameters": list(parameters),
            "axes": axes,
            "metrics": metrics,
            "units": units,
            "traces": self.inside(folder / "traces.parquet") is not None,
        }

    def _manifest(self, folder: Path, path: str) -> tuple[dict, str]:
        """A sweep folder's swept parameters and scenario kind, from its ``sweep.json``
        (none: no parameters, a servo's)."""
        manifest_path = self.confined(str(folder / "sweep.json"), what="path")
        manifest = _json_object(manifest_path, path, "sweep.json") if manifest_path.is_file() else {}
        described = manifest.get("sweep", {})
        parameters = described.get("parameters", {}) if isinstance(described, dict) else None
        base = described.get("base", {}) if isinstance(described, dict) else None
        kind = base.get("kind", "ehsa") if isinstance(base, dict) else None
        if not isinstance(parameters, dict) or not (isinstance(kind, str) and kind in SCENARIO_KINDS):
            raise Refused(f"path = {path!r}: its sweep.json is not a sweep's manifest")
        return parameters, kind

    def sweep_traces(self, path: str, run: str) -> dict:
        """One run's kept traces from a sweep folder, ``{"t": […], name: […]}`` in SI."""
        from .sweep import read_traces

        folder, _ = self.result_file(path, "traces.parquet", "a sweep folder without kept traces")
        if not (isinstance(run, str) and run.isascii() and run.isdigit() and len(run) < 19):
            raise Refused(f"run = {run!r}: expected a run number")
        number = int(run)
        with _readable(path, "traces.parquet"):
            traces = read_traces(folder, [number])
            if number not in traces:
                raise Refused(f"run = {number}: no kept traces (failed, or not in this sweep)")
            kept = {name: np.asarray(values, dtype=float) for name, values in traces[number].items()}
        for name, values in kept.items():
            if not np.isfinite(values).all():
                raise Refused(
                    f"path = {path!r}: run {number}'s kept {name} is not finite (its traces.parquet "
                    "is not as ehsa writes it)"
                )
        return {name: values.tolist() for name, values in kept.items()}

    def fit(self, path: str) -> dict:
        """An identification folder's ``fit.json`` and the path of its figure."""
        folder, fit_path = self.result_file(path, "fit.json", "not an identification folder")
        figure = self.inside(folder / "fit.png")
        return {
            "fit": _json_object(fit_path, path, "fit.json"),
            "figure": figure.relative_to(self.root).as_posix() if figure else None,
        }

    def diagnosis(self, path: str) -> dict:
        """A diagnosis folder's ``diagnosis.json`` and the path of its figure."""
        folder, found = self.result_file(path, "diagnosis.json", "not a diagnosis folder")
        figure = self.inside(folder / "diagnosis.png")
        return {
            "diagnosis": _json_object(found, path, "diagnosis.json"),
            "figure": figure.relative_to(self.root).as_posix() if figure else None,
        }

    def image(self, path: str) -> bytes:
        """A PNG figure of a result folder."""
        image = self.confined(path, what="path")
        if image.suffix != ".png" or not image.is_file():
            raise Refused(f"path = {path!r}: not a PNG figure of a result folder")
        with _readable(path, image.name):
            return image.read_bytes()


# -- helpers ---------------------------------------------------------------------------


@contextmanager
def _readable(path: str, name: str):
    """A result file that cannot be read (damaged, half-written) as one line, not a 500."""
    try:
        yield
    except Refused:
        raise
    except (OSError, ValueError, RecursionError) as error:  # pyarrow's errors are ValueErrors too
        raise Refused(f"path = {path!r}: its {name} cannot be read ({type(error).__name__})") from None


def _resolved(path: Path, name: Any, what: str) -> Path:
    """``path`` with its links followed; refused in one line where the system cannot
    name it (a name longer than it allows, a loop of links)."""
    try:
        resolved = path.resolve()
        resolved.exists()  # the system's verdict on a name too long, which resolving does not ask
    except RuntimeError:  # a loop of symbolic links (Python < 3.13)
        raise Refused(f"{what} = {name!r}: a loop of symbolic links") from None
    except OSError as error:
        raise Refused(f"{what} = {name!r}: not a path this system can open ({error.strerror})") from None
    return resolved


def _json_object(file: Path, path: str, name: str) -> dict:
    """The JSON object of a result folder's file ``name``, as ehsa writes it: a
    non-finite number (``NaN``, which JSON has not) or damage is one line, not a 500."""

    def non_finite(word: str):
        raise Refused(f"path = {path!r}: its {name} holds {word}, not a JSON number (ehsa writes none)")

    with _readable(path, name):
        data = json.loads(file.read_text(encoding="utf-8"), parse_constant=non_finite)
    if not isinstance(data, dict):
        raise Refused(f"path = {path!r}: its {name} is not a JSON object")
    return data


def _is_scenario_file(path: Path, root: Path) -> bool:
    """Whether ``path`` lies under ``root`` (its links followed) and reads as a scenario
    file (not a sweep's or a fit's, which name a ``scenario``; not too large to open)."""
    try:
        if not path.resolve().is_relative_to(root) or path.stat().st_size > LIMITS["body_bytes"]:
            return False
        return "scenario" not in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, RuntimeError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return False


def _summary(model) -> str:
    """A table's meaning for the page: its docstring's first paragraph in plain words."""
    return plain_text((model.__doc__ or "").strip().split("\n\n")[0])


def _unit(kind: str, name: str) -> str:
    """The unit of a sweep's column ``name``: a metric's, or a scenario key's."""
    return METRICS[name].unit if name in METRICS else key_unit(kind, name)


def starting_values(signal, kind: str, duration: float) -> dict[str, Any]:
    """Values for the keys of the signal shape ``kind`` that replaces ``signal`` in a run
    of ``duration`` [s], for the page to start from (ehsa itself gives a new shape no
    defaults): a key both shapes have keeps its value; ``initial`` and ``offset``, the
    value before ``time``, stand for each other; the shape's own keys fit the window
    W from ``time`` to the end of the run: four periods of a sine or square wave in W,
    a ramp or chirp over W/2 (the chirp from 2/W to 20/W Hz), phase 0, duty 0.5; a
    new table runs from the old signal's value at t = 0 to its value at the end."""
    old = signal.model_dump()
    before = old.get("initial", old.get("offset", signal.value(0.0)))
    after = old.get("amplitude", signal.value(duration))
    start = old.get("time", 0.0)
    window = duration - start if duration > start else duration
    rounded = lambda x: float(f"{x:.3g}")  # noqa: E731
    derived = {
        "initial": before,
        "offset": before,
        "amplitude": after,
        "time": start,
        "duration": rounded(window / 2),
        "frequency": rounded(4 / window),
        "start_frequency": rounded(2 / window),
        "end_frequency": rounded(20 / window),
        "phase": 0.0,
        "duty": 0.5,
        "times": [0.0, duration],
        "values": [float(signal.value(0.0)), float(signal.value(duration))],
    }
    fields = shape_models()[kind].model_fields
    return {name: old.get(name, derived.get(name)) for name in fields if name != "kind"}


def _control(info, value: Any = None) -> dict:
    value = info.default if value is None else value
    return {
        "key": info.key,
        "symbol": info.symbol,
        "unit": info.unit,
        "value": "" if value is None else _as_text(value),
        "allowed": ", ".join(info.choices) if info.choices else info.allowed,
        "description": plain_text(info.description),
        "choices": list(info.choices),
    }


def _as_text(value: Any) -> str:
    """A value as a command-line override takes it back (``1e-06``, ``stick-slip``, ``[0, 1]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return str(value)


def _cell(path: str, column: str, value: Any) -> Any:
    """A run table's cell as JSON takes it: a missing metric (NaN in Parquet) as None;
    a cell that is no number, word or None is not a sweep's."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is not None and not isinstance(value, (str, int, float)):
        odd = type(value).__name__
        raise Refused(
            f"path = {path!r}: its runs.parquet is not a sweep's run table ({column} holds a {odd})"
        )
    return value


def _run_payload(result) -> dict:
    return {
        "label": result.scenario.friction.model,
        "t": result.t.tolist(),
        "traces": {c: getattr(result, c).tolist() for c in result.channels if c != "t"},
        "metrics": result.metrics,  # finite: simulate() refuses a result that is not
    }


# -- HTTP ------------------------------------------------------------------------------


class Activity:
    """When the server last finished answering, and how many answers are under way (for
    the idle stop, which waits for no answer to be under way)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.last, self.busy = time.monotonic(), 0

    def __enter__(self):
        with self.lock:
            self.busy += 1

    def __exit__(self, *exc):
        with self.lock:
            self.busy -= 1
            self.last = time.monotonic()

    def idle(self) -> float:
        """Seconds since the last answer [s]; 0 while one is under way."""
        with self.lock:
            return 0.0 if self.busy else time.monotonic() - self.last


def handler_for(explorer: Explorer, activity: Activity, hosts: set[str] | None):
    """The request handler class bound to ``explorer``. ``hosts`` are the ``Host``
    headers it answers (None: any): a page served from elsewhere that resolves its own
    name to this machine (DNS rebinding) is refused, and so is a cross-site request
    (a foreign ``Origin``, or a POST that is not JSON, which a browser cannot send
    across sites without asking first)."""

    class Handler(BaseHTTPRequestHandler):
        server_version = "ehsa-serve"
        timeout = 30  # [s] a client that stops sending loses its connection, not a thread for good

        def log_message(self, format, *args):  # quiet: the terminal is the user's
            pass

        def log_error(self, format, *args):  # a timed-out or malformed request: one line on stderr
            sys.stderr.write(f"ehsa serve: {self.address_string()}: {format % args}\n")

        def do_GET(self):
            self._answer("GET")

        def do_POST(self):
            self._answer("POST")

        def _answer(self, method: str) -> None:
            with activity:
                try:
                    self._respond(method)
                except GONE:  # the client left before its answer (a closed tab, a reload)
                    self.close_connection = True

        def _respond(self, method: str) -> None:
            url = urlsplit(self.path)
            query = {k: v[0] for k, v in parse_qs(url.query).items()}
            try:
                self._check_origin(method)
                body = self._body() if method == "POST" else {}
                kind, payload = route(explorer, method, url.path, query, body)
                self._send(HTTPStatus.OK, kind, payload)
            except Refused as error:
                self._send_error(error.status, str(error))
            except ScenarioError as error:
                self._send_error(HTTPStatus.UNPROCESSABLE_ENTITY, str(error))
            except GONE:
                raise
            except Exception as error:  # the server stays up; the page shows one line, stderr too
                self.log_error("%s %s: internal error (%r)", method, url.path, error)
                self._send_error(
                    HTTPStatus.INTERNAL_SERVER_ERROR, f"internal error ({type(error).__name__}: {error})"
                )

        def _check_origin(self, method: str) -> None:
            host, origin = self.headers.get("Host", ""), self.headers.get("Origin")
            if hosts is not None and host not in hosts:
                raise Refused(
                    f"Host = {host!r}: this explorer answers only {', '.join(sorted(hosts))}",
                    HTTPStatus.FORBIDDEN,
                )
            if origin is not None and origin != f"http://{host}":
                raise Refused(
                    f"Origin = {origin!r}: a request from another site is refused", HTTPStatus.FORBIDDEN
                )
            kind = self.headers.get("Content-Type", "")
            if method == "POST" and not kind.startswith("application/json"):
                raise Refused(
                    f"Content-Type = {kind!r}: the API takes application/json",
                    HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                )

        def _body(self) -> dict:
            length = self.headers.get("Content-Length")
            if length is None or not (length.isascii() and length.isdigit()):
                raise Refused("a request body needs its Content-Length", HTTPStatus.LENGTH_REQUIRED)
            if int(length) > LIMITS["body_bytes"]:
                raise Refused(
                    f"request body of {length} bytes: at most {LIMITS['body_bytes']}",
                    HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                )
            data = self._read_body(int(length))
            try:
                body = json.loads(data or b"{}")
            except (json.JSONDecodeError, UnicodeDecodeError, RecursionError, ValueError):
                raise Refused("request body: not JSON (or a number too long to read)") from None
            if not isinstance(body, dict):
                raise Refused("request body: expected a JSON object")
            return body

        def _read_body(self, length: int) -> bytes:
            """The ``length`` bytes of the body; refused (and the connection closed) when
            fewer come: the client closed its side, or sent nothing for :data:`BODY_PAUSE`."""
            chunks, received = [], 0
            self.connection.settimeout(BODY_PAUSE)
            try:
                while received < length and (chunk := self.rfile.read1(length - received)):
                    chunks.append(chunk)
                    received += len(chunk)
            except TimeoutError:
                pass
            finally:
                self.connection.settimeout(self.timeout)
            if received < length:
                self.close_connection = True
                raise Refused(
                    f"request body: {received} of the {length} bytes its Content-Length announces "
                    f"(then nothing for {BODY_PAUSE:g} s, or the connection closed)"
                )
            return b"".join(chunks)

        def _send(self, status: HTTPStatus, kind: str, payload: bytes) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(payload)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.end_headers()
            self.wfile.write(payload)

        def _send_error(self, status: HTTPStatus, message: str) -> None:
            if self.command == "POST" and status == HTTPStatus.REQUEST_ENTITY_TOO_LARGE:
                self.close_connection = True  # the unread body is not read
            self._send(status, "application/json", json.dumps({"error": _capped(message)}).encode())

    return Handler


def _capped(message: str, clauses: int = 20, characters: int = 4000) -> str:
    """A message of many clauses (``"; "``-joined) cut to its first ``clauses``."""
    parts = message.split("; ")
    if len(parts) > clauses:
        message = "; ".join(parts[:clauses]) + f"; … and {len(parts) - clauses} more"
    return message if len(message) <= characters else message[:characters] + "…"


#: What a client that leaves mid-request raises: a reset or closed connection, or one
#: that stopped reading or sending for the handler's timeout.
GONE = (ConnectionError, TimeoutError)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    request_queue_size = 128  # connections waiting while the runs hold the interpreter

    def handle_error(self, request, client_address):
        """A client that left mid-request is no error; anything else is one line on
        stderr, not a traceback."""
        error = sys.exc_info()[1]
        if not isinstance(error, GONE):
            sys.stderr.write(f"ehsa serve: {client_address[0]}: {type(error).__name__}: {error}\n")


class _IPv6Server(_Server):
    address_family = socket.AF_INET6


def _as_json(data) -> tuple[str, bytes]:
    """An answer of JSON; a non-finite number in it is a bug, never sent as NaN."""
    return "application/json", json.dumps(data, allow_nan=False).encode()


def route(explorer: Explorer, method: str, path: str, query: dict, body: dict) -> tuple[str, bytes]:
    """The answer to one request: its content type and bytes."""
    if method == "GET" and path in ("/", "/index.html"):
        return "text/html; charset=utf-8", (STATIC / "index.html").read_bytes()
    if method == "GET" and path.startswith("/static/"):
        name = path.removeprefix("/static/")
        if "/" in name or Path(name).suffix not in STATIC_TYPES or not (STATIC / name).is_file():
            raise Refused(f"{path}: no such file", HTTPStatus.NOT_FOUND)
        return f"{STATIC_TYPES[Path(name).suffix]}; charset=utf-8", (STATIC / name).read_bytes()
    if method == "GET" and path == "/api/start":
        return _as_json(
            {
                "start": explorer.start,
                "presets": presets(),
                "models": list(FRICTION_LAWS),
                "limits": LIMITS,
                "root": str(explorer.root),
                **explorer.listing(),
            }
        )
    if method == "POST" and path == "/api/scenario":
        return _as_json(explorer.controls(explorer.scenario(body.get("source"), body.get("overrides"))))
    if method == "POST" and path == "/api/shape":
        return _as_json(explorer.shape(body))
    if method == "POST" and path == "/api/run":
        return _as_json(explorer.run(body))
    if method == "POST" and path in ("/api/download/toml", "/api/download/csv"):
        return explorer.download(path.rsplit("/", 1)[1], body)
    if method == "GET" and path == "/api/sweep":
        return _as_json(explorer.sweep(query.get("path")))
    if method == "GET" and path == "/api/sweep/traces":
        return _as_json(explorer.sweep_traces(query.get("path"), query.get("run")))
    if method == "GET" and path == "/api/fit":
        return _as_json(explorer.fit(query.get("path")))
    if method == "GET" and path == "/api/diagnosis":
        return _as_json(explorer.diagnosis(query.get("path")))
    if method == "GET" and path == "/api/image":
        return "image/png", explorer.image(query.get("path"))
    if path in ROUTES:
        raise Refused(f"{method} {path}: takes {ROUTES[path]}", HTTPStatus.METHOD_NOT_ALLOWED)
    raise Refused(f"{method} {path}: no such page or API", HTTPStatus.NOT_FOUND)


#: The API's paths and the method each takes (for the message to a wrong one).
ROUTES = {
    "/": "GET",
    "/api/start": "GET",
    "/api/scenario": "POST",
    "/api/shape": "POST",
    "/api/run": "POST",
    "/api/download/toml": "POST",
    "/api/download/csv": "POST",
    "/api/sweep": "GET",
    "/api/sweep/traces": "GET",
    "/api/fit": "GET",
    "/api/diagnosis": "GET",
    "/api/image": "GET",
}


def serve(
    explorer: Explorer,
    host: str = "127.0.0.1",
    port: int = 8050,
    stop_after: float | None = None,
    ready=print,
) -> None:
    """Serve ``explorer`` on ``host:port`` until interrupted, or once ``stop_after``
    seconds [s] pass with no request under way; ``ready(url)`` is called once it listens.
    On a loopback address only the ``Host`` names it is reached by are answered: the one
    printed, its address and ``localhost``."""
    if not host:
        raise ScenarioError(
            "host = '': expected an address or a name of this machine (0.0.0.0: every interface)", "host"
        )
    activity = Activity()
    server_class = _IPv6Server if ":" in host else _Server
    try:
        server = server_class((host, port), handler_for(explorer, activity, None))
    except socket.gaierror as error:
        raise ScenarioError(
            f"host = {host!r}: not an address of this machine ({error.strerror})", "host"
        ) from None
    except OSError as error:
        raise ScenarioError(
            f"port = {port}: cannot listen on {host}:{port} ({error.strerror or error})", "port"
        ) from None
    address, bound = server.server_address[:2]
    named = f"[{host}]" if ":" in host else host
    if is_loopback(host):
        server.RequestHandlerClass = handler_for(explorer, activity, answered_hosts(host, address, bound))
    if stop_after is not None:

        def watch():
            while activity.idle() < stop_after:
                time.sleep(min(1.0, stop_after / 4))
            server.shutdown()

        threading.Thread(target=watch, daemon=True).start()
    ready(f"http://{named}:{bound}/")
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        server.server_close()


def answered_hosts(host: str, address: str, port: int) -> set[str]:
    """The ``Host`` headers an explorer listening on the loopback ``host`` (bound to
    ``address:port``) answers: the names it is reached by — the one it prints, its
    address and ``localhost`` — with the port (and without it on port 80, which a
    browser leaves out)."""
    names = {f"[{name}]" if ":" in name else name for name in (host, address)} | {"localhost"}
    return {f"{name}:{port}" for name in names} | (names if port == 80 else set())


def is_loopback(host: str) -> bool:
    """Whether ``host`` is an address (or the name) of this machine's loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
