"""The outcome of a run: named traces, the metrics (docs: theory/stepping) and their views."""

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._io import write_all_atomically
from .errors import ScenarioError
from .metrics import METRICS

#: Rows formatted at once when a CSV is written (bounds the text held in memory).
CSV_ROWS_AT_ONCE = 100_000

#: Every trace either scenario kind has, with its SI unit and meaning.
TRACES = {
    "t": ("s", "time"),
    "com": ("m", "commanded position Com"),
    "xj": ("m", "jack position XJ"),
    "dxj": ("m/s", "jack velocity DXJ"),
    "xs": ("m", "spool position XS"),
    "p12": ("Pa", "differential pressure P12"),
    "qj": ("m^3/s", "flow to the jack QJ"),
    "cor": ("A", "servovalve current Cor"),
    "fr": ("N", "external load FR"),
    "p1": ("Pa", "pressure in chamber 1 P1 (compressible fluid)"),
    "p2": ("Pa", "pressure in chamber 2 P2 (compressible fluid)"),
    "x": ("m", "bench mass position"),
    "v": ("m/s", "bench mass velocity"),
    "force": ("N", "external force on the bench mass"),
    "fatt": ("N", "active force Fatt"),
    "ff": ("N", "friction force FF"),
}


def provenance(scenario) -> str:
    """What every output records: the ehsa version and the resolved scenario."""
    from . import __version__

    lines = [f"ehsa {__version__}", f"scenario: {scenario.source}", "resolved scenario:"]
    return "\n".join(lines + scenario.to_toml().splitlines())


def trace_steps(steps: int, stride: int) -> np.ndarray:
    """The steps a trace keeps: ``0, stride, 2·stride, …`` and always the last, ``N``."""
    rows = np.arange(0, steps + 1, stride)
    return rows if rows[-1] == steps else np.append(rows, steps)


def sidecar(path: str | Path) -> Path:
    """Where the metadata of the CSV ``path`` goes: ``PATH.json`` beside it."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def write_table(path: str | Path, header: list[str], rows: list[list[str]], metadata: dict) -> Path:
    """A small table as CSV, one line of column names then the rows, with ``metadata``
    (provenance, units) in :func:`sidecar`; both whole or not at all."""
    path = Path(path)
    text = "\n".join(",".join(row) for row in [header, *rows]) + "\n"
    write_all_atomically(
        {
            path: lambda tmp: tmp.write_text(text, encoding="utf-8"),
            sidecar(path): lambda tmp: tmp.write_text(json.dumps(metadata, indent=1), encoding="utf-8"),
        }
    )
    return path


def scenario_metadata(scenario) -> dict[str, Any]:
    """The provenance of an output made from ``scenario``: ehsa's version, the
    scenario's source and its resolved tables."""
    from . import __version__

    return {"ehsa_version": __version__, "source": scenario.source, "scenario": scenario.to_dict()}


@dataclass(frozen=True, eq=False)
class Result:
    """Traces sampled every ``solver.output_dt`` (row ``i`` holds the state at ``t[i]``
    and what step ``i`` computes from it) and metrics from every step.

    The traces are attributes: ``t, com, xj, dxj, xs, p12, qj, cor, fr, fatt, ff`` for a
    servomechanism, ``t, x, v, force, fatt, ff`` for the friction bench.
    """

    scenario: Any
    channels: dict[str, np.ndarray]
    metrics: dict[str, Any]

    @classmethod
    def from_traces(
        cls, scenario, names, traces: np.ndarray, metrics: dict, stride: int | None = None
    ) -> "Result":
        """Wrap a kernel's trace array (one column per name, rows at the steps
        :func:`ehsa.result.trace_steps` gives for ``stride``, by default ``solver.output_every``)."""
        solver = scenario.solver
        rows = trace_steps(solver.steps, stride or solver.output_every)
        channels = {"t": rows * solver.dt}
        channels.update((name, traces[:, j].copy()) for j, name in enumerate(names))
        return cls(scenario=scenario, channels=channels, metrics=metrics)

    def __getattr__(self, name: str) -> np.ndarray:
        channels = self.__dict__.get("channels", {})
        if name in channels:
            return channels[name]
        raise AttributeError(f"Result has no trace {name!r} (traces: {', '.join(channels)})")

    def __dir__(self):
        return [*super().__dir__(), *self.channels]

    @property
    def err(self) -> np.ndarray:
        """Position error ``Com − XJ`` [m] (servomechanism)."""
        return self.com - self.xj

    @property
    def rest_phase_start(self) -> float:
        """Where the rest phase begins [s], the figures' zoom: when the speed (``dxj``, or
        the bench's ``v``), past its peak, first falls below 5 % of that peak, just before
        the stop (or the slow creep) that tells the friction models apart."""
        speed = np.abs(self.dxj if "dxj" in self.channels else self.v)
        peak = int(np.argmax(speed))
        slow = np.flatnonzero(speed[peak:] < 0.05 * speed[peak])
        return float(self.t[peak + slow[0] if slow.size else -1])

    def header(self) -> str:
        """The provenance every output carries: ehsa version and resolved scenario."""
        return provenance(self.scenario)

    def to_csv(self, path: str | Path) -> Path:
        """Write the traces as CSV: one line of column names (the trace names), then
        one row per sample, so that any CSV reader takes it as it is
        (``pandas.read_csv(path)``). The units, the metrics, the ehsa version and the
        resolved scenario go beside it, in ``PATH.json`` (:meth:`metadata`)."""
        path = Path(path)
        if not self.channels:
            raise ScenarioError(
                "to_csv: this result keeps no traces (simulate_many keeps only those "
                "named in its traces argument)"
            )

        def write_rows(tmp: Path) -> None:
            columns = list(self.channels.values())
            with tmp.open("w", encoding="utf-8") as file:
                file.write(",".join(self.channels) + "\n")
                for start in range(0, len(columns[0]), CSV_ROWS_AT_ONCE):
                    block = np.column_stack([c[start : start + CSV_ROWS_AT_ONCE] for c in columns])
                    np.savetxt(file, block, delimiter=",", fmt="%.17g")

        write_all_atomically(
            {
                path: write_rows,
                sidecar(path): lambda tmp: tmp.write_text(
                    json.dumps(self.metadata(), indent=1), encoding="utf-8"
                ),
            }
        )
        return path

    def to_frame(self):
        """The traces as a ``pandas.DataFrame``, one column per trace (SI units, as
        :data:`ehsa.result.TRACES`), indexed by ``t`` [s]; the metrics and the provenance in its
        ``attrs`` (:meth:`metadata`). Needs pandas (``pip install 'ehsa[frame]'``).

        Returns
        -------
        pandas.DataFrame
        """
        try:
            import pandas
        except ImportError:
            raise ImportError("Result.to_frame needs pandas: pip install 'ehsa[frame]'") from None
        if not self.channels:
            raise ScenarioError(
                "to_frame: this result keeps no traces (simulate_many keeps only those "
                "named in its traces argument)"
            )
        frame = pandas.DataFrame(
            {k: v for k, v in self.channels.items() if k != "t"},
            index=pandas.Index(self.channels["t"], name="t"),
        )
        frame.attrs.update(self.metadata())
        return frame

    def metadata(self) -> dict[str, Any]:
        """What an output of this result records beside its data: the ehsa version, the
        scenario's source and resolved tables, each trace's unit and meaning, and the
        metrics with their units."""
        return {
            **scenario_metadata(self.scenario),
            "traces": {
                name: {"unit": TRACES[name][0], "description": TRACES[name][1]} for name in self.channels
            },
            "metrics": {
                name: {"value": value, "unit": METRICS[name].unit} for name, value in self.metrics.items()
            },
        }

    def plot(self, path: str | Path | None = None):
        """The response figure (matplotlib ``Figure``); saved when given a ``path`` in
        the format its suffix names (``.png``, ``.pdf``, ``.svg``), with the provenance
        in the file's metadata."""
        from .plotting import plot_result, save_figure

        needed = (
            ("t", "x", "v", "force", "fatt", "ff")
            if not self.scenario.servo
            else ("t", "com", "xj", "dxj", "xs", "p12", "fr", "fatt", "ff")
        )
        missing = [name for name in needed if name not in self.channels]
        if missing:
            raise ScenarioError(
                f"plot: the figure needs the traces {', '.join(needed)}; this result "
                f"lacks {', '.join(missing)} (simulate_many keeps only those it is asked for)"
            )
        figure = plot_result(self)
        if path is not None:
            save_figure(figure, path, self.header())
        return figure
