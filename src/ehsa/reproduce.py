"""The reproduction of the paper's Figures 10-15 and the load-sensitive case.

Alimhillaj, Lamani, Dalla Vedova, "Simulation of an Aerospace Electrohydraulic
Servomechanism, with different Coulomb Friction models", J. Phys.: Conf. Ser. 2716
(2024) 012052, doi:10.1088/1742-6596/2716/1/012052.
"""

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from numba.core import event

from . import __version__
from ._io import write_text_atomically
from .blocks import FRICTION_LAWS
from .plotting import plot_comparison, save_figure
from .result import Result
from .scenario import load_scenario
from .simulation import simulate

PAPER = "Alimhillaj, Lamani, Dalla Vedova, J. Phys.: Conf. Ser. 2716 (2024) 012052"


@dataclass(frozen=True)
class Case:
    """A reproduced case: its preset, the paper's figure and what the paper reports."""

    preset: str
    figure: str
    paper_reports: str

    @property
    def stem(self) -> str:
        """File name of the case's outputs, e.g. ``fig10_pcomg2``."""
        number = self.figure.removeprefix("Fig. ")
        return f"fig{number}_{self.preset}" if number.isdigit() else self.preset


CASES = (
    Case(
        "pcomg2",
        "Fig. 10",
        "error changes sign at about 0.021 s; the jack then stays at rest with a persistent, constant error",
    ),
    Case("pcomg2-mv", "Fig. 11", "as Fig. 10 up to the overshoot, then a slow convergence, no rest"),
    Case(
        "pcomg2-md",
        "Fig. 12",
        "as Fig. 10 up to the overshoot, then a slow convergence "
        "with a velocity reversal at nearly every step",
    ),
    Case(
        "pcarg2",
        "Fig. 13",
        "peak at about 0.017 s, then rest with a persistent error: the load plus a share of static friction",
    ),
    Case("pcarg2-mv", "Fig. 14", "as Fig. 13 up to the peak, then a slow convergence, no rest"),
    Case("pcarg2-md", "Fig. 15", "as Fig. 13 up to the peak, then velocity reversals at nearly every step"),
    Case(
        "pcarg2-ls",
        "§2.5.1",
        "(not simulated in the paper) the load-sensitive model of Eq. 6-7 on the Fig. 13 load",
    ),
)


#: What :func:`reproduce` tells its ``progress``: stages done, stages in all, the next one.
Progress = Callable[[int, int, str], None]


def reproduce(
    out_dir: str | Path, overrides: Mapping[str, Any] | None = None, progress: Progress | None = None
) -> dict[str, Result]:
    """Run every case, write its figure, the comparison figure and ``report.md`` into
    ``out_dir``; ``overrides`` apply to every case. Every case is run before a file is
    written. ``progress(done, total, stage)`` is told each stage before it starts (a
    case's run, a figure, the comparison and the report), and ``(total, total, "")`` at
    the end.

    The traces keep every step, so that the per-step chattering of the discontinuous
    model is drawn as it is rather than aliased by a coarser sampling.
    """
    out = Path(out_dir)
    scenarios = {case.preset: _every_step(case.preset, overrides) for case in CASES}
    stages = [f"run {case.preset} ({case.figure})" for case in CASES]
    stages += [f"draw {case.stem}.png" for case in CASES] + ["draw comparison.png and write report.md"]

    def tell(done: int) -> None:
        if progress is not None:
            progress(done, len(stages), stages[done] if done < len(stages) else "")

    results = {}
    for done, case in enumerate(CASES):
        tell(done)
        results[case.preset] = simulate(scenarios[case.preset])
    for done, case in enumerate(CASES, len(CASES)):
        tell(done)
        results[case.preset].plot(out / f"{case.stem}.png")
    tell(len(stages) - 1)
    comparison = plot_comparison(
        {
            "PCOMG2, step command 0.2 mm (Fig. 10-12)": [
                results[p] for p in ("pcomg2", "pcomg2-mv", "pcomg2-md")
            ],
            "PCARG2, step load 8000 N (Fig. 13-15 and load-sensitive)": [
                results[p] for p in ("pcarg2", "pcarg2-mv", "pcarg2-md", "pcarg2-ls")
            ],
        }
    )
    provenance = "\n".join(results[case.preset].header() for case in CASES)
    save_figure(comparison, out / "comparison.png", provenance)
    write_text_atomically(out / "report.md", report(results))
    tell(len(stages))
    return results


class _Once(event.Listener):
    """Calls ``say()`` at the first event it hears, never again."""

    def __init__(self, say: Callable[[], None]):
        self.say, self.heard = say, False

    def on_start(self, heard: event.Event) -> None:
        if not self.heard:
            self.heard = True
            self.say()

    def on_end(self, heard: event.Event) -> None:
        pass


@contextmanager
def compile_notice(say: Callable[[], None]) -> Iterator[None]:
    """Within it, ``say()`` once as numba starts compiling a function of the core: on the
    first run on a machine (or after an edit of the core), never when numba loads the
    compiled core from its on-disk cache."""
    with event.install_listener("numba:compile", _Once(say)):
        yield


def _every_step(preset: str, overrides: Mapping[str, Any] | None):
    scenario = load_scenario(preset, overrides)
    return scenario.updated({"solver.output_dt": scenario.solver.dt})


def _fmt(value: float | None, scale: float = 1.0, digits: int = 4) -> str:
    return "none" if value is None else f"{value * scale:.{digits}g}"


def report(results: Mapping[str, Result]) -> str:
    """The markdown report: metrics of every case, what each model does, and the step."""
    reference = results["pcomg2"].scenario
    dt = reference.solver.dt
    c = reference.hydraulic_damping
    mass = reference.actuator.mass
    lines = [
        "# ehsa reproduction of the paper's Figures 10-15",
        "",
        f"{PAPER}, doi:10.1088/1742-6596/2716/1/012052.",
        "",
        f"Made by ehsa {__version__} on "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}, with the reference "
        f"stepping at **dt = {dt:g} s** (dt·c/MJ = {dt * c / mass:.3f}, stability limit "
        f"{reference.dt_limit:.4g} s); the figures draw every step. The results below "
        "depend on that step; see "
        "[The step](#the-step).",
        "",
        "## Metrics",
        "",
        "| case | paper | friction model | error sign change [s] | rest time [s] | "
        "final error [µm] | velocity reversals | friction work [J] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for case in CASES:
        r = results[case.preset]
        m = r.metrics
        lines.append(
            f"| {case.preset} | {case.figure} | {r.scenario.friction.model} | "
            f"{_fmt(m['error_sign_change_time'])} | {_fmt(m['rest_time'])} | "
            f"{_fmt(m['final_error'], 1e6)} | {m['velocity_reversals']} | "
            f"{_fmt(m['friction_work'])} |"
        )
    lines += ["", "What the paper reports, case by case:", ""]
    lines += [f"- **{case.preset}** ({case.figure}): {case.paper_reports}." for case in CASES]

    load_case = results["pcarg2"].scenario
    fr = load_case.load.amplitude
    fsj = load_case.friction.static_force
    k = load_case.position_stiffness
    lines += [
        "",
        f"The rest error of PCARG2 must lie in the static band [(FR − FSJ)/K, (FR + FSJ)/K] "
        f"= [{(fr - fsj) / k * 1e6:.3f}, {(fr + fsj) / k * 1e6:.3f}] µm with "
        f"K = AJ·GP·GM·GAP/KFS = {k:.4g} N/m; it is "
        f"{results['pcarg2'].metrics['final_error'] * 1e6:.3f} µm. Without friction it "
        f"would be FR/K = {fr / k * 1e6:.3f} µm.",
        "",
        "## The friction models",
        "",
    ]
    used = dict.fromkeys(results[case.preset].scenario.friction.model for case in CASES)
    for name in used:
        law = FRICTION_LAWS[name]
        lines.append(f"- **{name}**: {law.law}. {law.behaviour}")

    chv = results["pcomg2-mv"].scenario.friction.viscous_gain
    lines += [
        "",
        "## The step",
        "",
        f"The velocity update carries the hydraulic damping c = AJ²·GP/GQ + CJ = {c:.4g} "
        f"N·s/m, so explicit stepping is stable for dt < 2·MJ/c = {reference.dt_limit:.4g} s; "
        f"here dt·c/MJ = {dt * c / mass:.3f}. Both numerical pathologies depend on it:",
        "",
        "- the discontinuous model's chattering has zero mean friction at this step, so its "
        "jack ends near the frictionless answer; as dt → 0 it tends to the sliding-mode "
        "(Filippov) solution, which is stick-slip with FSJ = FDJ;",
        f"- the hyperviscous model (CHV = {chv:g} N·s/m) creeps without chattering while "
        f"dt·(c + CHV)/MJ = {dt * (c + chv) / mass:.3f} < 2; with an excessive CHV "
        "(e.g. 2e7 N·s/m at this step) it chatters like the discontinuous one.",
        "",
        "The stick-slip and load-sensitive models rest exactly (DXJ = 0.0) at any stable step.",
        "",
        "## Figures",
        "",
        "![comparison](comparison.png)",
        "",
    ]
    lines += [f"### {case.preset} ({case.figure})\n\n![{case.preset}]({case.stem}.png)\n" for case in CASES]
    lines += ["## Resolved scenarios", ""]
    for case in CASES:
        lines += [f"### {case.preset}", "", "```toml", results[case.preset].scenario.to_toml(), "```", ""]
    return "\n".join(lines)
