"""The outcome of a run: named traces, the metrics of SPEC §5 and their views."""

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._io import write_text_atomically
from .core.stepping import TRACE_CHANNELS
from .scenario import Scenario

#: Every trace, in CSV column order, with its SI unit and meaning.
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
    "fatt": ("N", "active force Fatt"),
    "ff": ("N", "friction force FF"),
}

#: Every metric with its unit and definition (SPEC §5).
METRICS = {
    "final_error": ("m", "Com − XJ at the last step"),
    "error_sign_change_time": ("s", "first time the position error changes sign"),
    "rest_time": ("s", "start of the final run of DXJ = 0 exactly"),
    "velocity_reversals": ("-", "steps at which DXJ changes sign"),
    "friction_work": ("J", "Σ FF·DXJ·dt, the energy friction dissipates"),
    "steps": ("-", "integration steps N"),
}


@dataclass(frozen=True, eq=False)
class Result:
    """Traces sampled every ``solver.output_dt`` (SPEC §5: row ``i`` holds the state at
    ``t[i]`` and what step ``i`` computes from it), and metrics from every step."""

    scenario: Scenario
    t: np.ndarray
    com: np.ndarray
    xj: np.ndarray
    dxj: np.ndarray
    xs: np.ndarray
    p12: np.ndarray
    qj: np.ndarray
    cor: np.ndarray
    fr: np.ndarray
    fatt: np.ndarray
    ff: np.ndarray
    metrics: dict[str, Any]

    @classmethod
    def from_traces(cls, scenario: Scenario, traces: np.ndarray, metrics: dict) -> "Result":
        """Wrap the kernel's trace array (columns ``TRACE_CHANNELS``)."""
        steps, every = scenario.solver.steps, scenario.solver.output_every
        rows = np.arange(0, steps + 1, every)
        if rows[-1] != steps:
            rows = np.append(rows, steps)
        channels = {name: traces[:, j].copy() for j, name in enumerate(TRACE_CHANNELS)}
        return cls(scenario=scenario, t=rows * scenario.solver.dt, metrics=metrics, **channels)

    @property
    def err(self) -> np.ndarray:
        """Position error ``Com − XJ`` [m]."""
        return self.com - self.xj

    def header(self) -> str:
        """The provenance every output carries: ehsa version and resolved scenario."""
        from . import __version__

        lines = [f"ehsa {__version__}", f"scenario: {self.scenario.source}", "resolved scenario:"]
        lines += self.scenario.to_toml().splitlines()
        return "\n".join(lines)

    def to_csv(self, path: str | Path) -> Path:
        """Write the traces as CSV (``#`` comment lines carry the provenance and units)."""
        units = ", ".join(f"{name} [{unit}]" for name, (unit, _) in TRACES.items())
        buffer = io.StringIO()
        np.savetxt(
            buffer,
            np.column_stack([getattr(self, name) for name in TRACES]),
            delimiter=",",
            fmt="%.17g",
            header=",".join(TRACES),
            comments="",
        )
        comment = "\n".join(f"# {line}" for line in [*self.header().splitlines(), f"units: {units}"])
        return write_text_atomically(path, f"{comment}\n{buffer.getvalue()}")

    def plot(self, path: str | Path | None = None):
        """The response figure (matplotlib ``Figure``); saved as PNG when ``path`` is given."""
        from .plotting import plot_response, save_figure

        figure = plot_response(self)
        if path is not None:
            save_figure(figure, path, self.header())
        return figure
