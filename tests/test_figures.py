"""Figures a reader can use, and the step-response metrics they are read with."""

import numpy as np
import pytest

import ehsa
from ehsa.plotting import CHATTER_WINDOW, save_figure

EVERY_STEP = {"solver.output_dt": 1e-6}


@pytest.mark.parametrize("preset", ["pcomg2", "pcomg2-mv", "pcomg2-md"])
def test_step_response_metrics_follow_their_definitions(run, preset):
    """From every-step traces: the way from XJ(0) to the final command, its 10 % and
    90 % crossings, the largest excursion beyond it, the last step outside 2 % of it."""
    r = run(preset, EVERY_STEP)
    m, way = r.metrics, r.com[-1] - r.xj[0]
    covered = (r.xj - r.xj[0]) / way
    assert m["rise_time"] == pytest.approx(
        r.t[np.argmax(covered >= 0.9)] - r.t[np.argmax(covered >= 0.1)], abs=1e-12
    )
    assert m["overshoot"] == pytest.approx(max(np.max(covered) - 1.0, 0.0), rel=1e-12, abs=1e-15)
    outside = np.flatnonzero(np.abs(r.xj - r.com[-1]) > 0.02 * abs(way))
    assert m["settling_time"] == pytest.approx(r.t[outside[-1] + 1], abs=1e-12)
    assert m["peak_velocity"] == np.max(np.abs(r.dxj))
    exact = ehsa.simulate(
        ehsa.load_scenario(preset.replace("-md", "").replace("-mv", ""), {"solver.method": "event"})
    )
    assert list(exact.metrics) == list(m)  # the event reference reports the same metrics


def test_a_load_step_has_no_step_response(run):
    m = run("pcarg2").metrics
    assert m["rise_time"] is None and m["overshoot"] is None and m["settling_time"] is None
    assert m["peak_velocity"] > 0


def panel(figure, ylabel, column=0):
    """The axes of ``figure`` with ``ylabel`` in ``column``."""
    rows = [ax for ax in figure.axes if ax.get_ylabel() == ylabel]
    return rows[column]


def labels(ax):
    return [line.get_label() for line in ax.get_lines()]


def test_the_load_is_drawn_in_load_cases(run):
    assert "FR" in labels(panel(run("pcarg2").plot(), "force [N]"))
    assert "FR" not in labels(panel(run("pcomg2").plot(), "force [N]"))


def test_the_chamber_pressures_are_traced_and_drawn_for_a_compressible_fluid(run):
    r = run("pcomg2", {"actuator.fluid": "compressible", "solver.duration": 0.01})
    assert np.allclose(r.p1 - r.p2, r.p12, rtol=0, atol=1e-6 * 21e6)
    assert {"P12", "P1", "P2"} <= set(labels(panel(r.plot(), "pressure [MPa]")))
    incompressible = run("pcomg2")
    assert "p1" not in incompressible.channels
    assert labels(panel(incompressible.plot(), "pressure [MPa]"))[0] == "P12"


def test_a_chattering_model_gets_a_per_step_window(run):
    r = run("pcomg2-md", EVERY_STEP)
    figure = r.plot()
    window = panel(figure, "DXJ [mm/s]", column=2)
    t, v = window.get_lines()[0].get_data()
    assert t.size == CHATTER_WINDOW and np.count_nonzero(np.diff(np.sign(v))) > CHATTER_WINDOW // 2
    assert len([ax for ax in figure.axes if ax.get_ylabel() == "DXJ [mm/s]"]) == 2 + 1
    assert len([ax for ax in run("pcomg2").plot().axes if ax.get_ylabel() == "DXJ [mm/s]"]) == 2
    assert "alias" not in figure.axes[2].get_title()


def test_a_sparsely_sampled_chatter_window_says_that_it_aliases(run):
    """Kept every 10 steps, a period-2 reversal is sampled at one phase: the window would
    look still, so its title says why."""
    r = run("pcomg2-md")
    assert r.scenario.solver.output_every == 10 and r.metrics["velocity_reversals"] > 10_000
    title = r.plot().axes[2].get_title()
    assert "sampled every 10 steps, the step-by-step reversals alias" in title


def test_friction_shows_where_it_equals_the_active_force_and_the_rest_is_marked(run):
    r = run("pcomg2")
    forces = panel(r.plot(), "force [N]")
    lines = {line.get_label(): line for line in forces.get_lines()}
    assert lines["FF"].get_linewidth() > 2 * lines["Fatt"].get_linewidth()  # FF wide, under
    assert forces.get_lines().index(lines["FF"]) < forces.get_lines().index(lines["Fatt"])
    rest = [line for line in forces.get_lines() if line.get_linestyle() == ":"]
    assert rest and rest[0].get_xdata()[0] == r.metrics["rest_time"]


def test_the_footer_is_clear_of_the_labels(tmp_path, run):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = run("pcomg2").plot()
    save_figure(figure, tmp_path / "f.png", "ehsa test\nmore")
    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)
    footer = next(t for t in figure.texts if t.get_text() == "ehsa test").get_window_extent(renderer)
    for ax in figure.axes:
        box = ax.get_tightbbox(renderer)
        assert not box.overlaps(footer), ax.get_xlabel()


def test_sweep_report_axes_carry_units_and_leave_constant_metrics_out(tmp_path):
    from ehsa import SweepTable, load_sweep, run_sweep
    from ehsa.plotting import plot_sweep_histograms, plot_sweep_scatter

    path = tmp_path / "sweep.toml"
    path.write_text(
        'scenario = "pcarg2"\nmetrics = ["final_error", "rest_time", "velocity_reversals", '
        '"friction_work", "steps"]\n[overrides]\n"solver.duration" = 0.04\n[parameters]\n'
        '"servovalve.flow_gain" = [0.18, 0.2, 0.22]\n"load.amplitude" = [6000.0, 8000.0]\n'
    )
    table = SweepTable.read(run_sweep(load_sweep(path), tmp_path / "out").parent)
    histograms = plot_sweep_histograms(table)
    shown = [ax.get_xlabel() for ax in histograms.axes if ax.get_visible()]
    assert shown == ["final_error [µm]", "rest_time [ms]", "friction_work [J]"]  # reversals, steps: constant
    assert (
        "velocity_reversals = 0" in histograms._suptitle.get_text()
        and "steps = 40000" in histograms._suptitle.get_text()
    )
    columns = {ax.get_position().x0 for ax in histograms.axes if ax.get_visible()}
    assert len(columns) == 2  # a grid, not one long row
    scatter = plot_sweep_scatter(table)
    assert {ax.get_xlabel() for ax in scatter.axes} == {"servovalve.flow_gain [m²/s]", "load.amplitude [N]"}
