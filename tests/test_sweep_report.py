"""The sweep report's figures read as ehsa's other outputs do: positions and errors in µm
or mm, times in ms, forces in N, and tick labels that are the values themselves (no
offset such as ``1e−6+2.223e−2`` to add in one's head)."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from ehsa import SweepTable, load_sweep, run_sweep
from ehsa.plotting import plot_sweep_histograms, plot_sweep_map, plot_sweep_scatter


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """Nine servos whose valve flow gain differs by a part in 2000: rest times that
    differ by microseconds around 22 ms, errors around 1 µm."""
    folder = tmp_path_factory.mktemp("sweep")
    path = folder / "sweep.toml"
    path.write_text(
        'scenario = "pcomg2"\nmetrics = ["final_error", "rest_time"]\n'
        '[overrides]\n"solver.duration" = 0.03\n[parameters]\n'
        '"servovalve.flow_gain" = [0.1999, 0.2, 0.2001]\n"load.amplitude" = [0.0, 0.5, 1.0]\n'
    )
    return SweepTable.read(run_sweep(load_sweep(path), folder / "out").parent)


def shown(figure) -> list:
    """Each drawn axis of ``figure`` as a reader sees it: its label, the numbers its tick
    labels print, and the offset text beside them."""
    FigureCanvasAgg(figure).draw()
    seen = []
    for ax in figure.axes:
        if not ax.get_visible():
            continue
        for axis in (ax.xaxis, ax.yaxis):
            labels = [t.get_text().replace("−", "-") for t in axis.get_ticklabels() if t.get_text()]
            if labels:
                seen.append(
                    (axis.get_label_text(), [float(x) for x in labels], axis.get_offset_text().get_text())
                )
    return seen


def test_the_report_draws_in_ehsas_units_with_plain_tick_labels(table):
    errors = table.numeric("final_error") * 1e6  # [µm]
    rests = table.numeric("rest_time") * 1e3  # [ms]
    assert 0 < np.ptp(rests) < 0.1 < rests.min()  # the case that drew offsets: a tiny spread far from 0
    figures = [plot_sweep_histograms(table), plot_sweep_scatter(table)]
    figures.append(plot_sweep_map(table, "rest_time", "servovalve.flow_gain", "load.amplitude"))
    axes = [axis for figure in figures for axis in shown(figure)]
    labels = {label for label, _, _ in axes}
    assert {
        "final_error [µm]",
        "rest_time [ms]",
        "servovalve.flow_gain [m²/s]",
        "load.amplitude [N]",
    } <= labels
    assert not labels - {
        "final_error [µm]",
        "rest_time [ms]",
        "servovalve.flow_gain [m²/s]",
        "load.amplitude [N]",
        "runs",
    }
    assert all(offset == "" for _, _, offset in axes)
    data = {
        "final_error [µm]": errors,
        "rest_time [ms]": rests,
        "servovalve.flow_gain [m²/s]": [0.1999, 0.2001],
    }
    for label, ticks, _ in axes:  # the ticks span what is drawn, in the label's unit
        if label in data and len(ticks) > 2:
            assert min(ticks) <= np.min(data[label]) and np.max(data[label]) <= max(ticks), label


def test_the_map_colours_and_labels_the_metric_in_its_unit(table):
    figure = plot_sweep_map(table, "final_error", "servovalve.flow_gain", "load.amplitude")
    drawn = figure.axes[0].collections[0].get_array()
    errors = table.numeric("final_error", every_run=True) * 1e6
    assert np.nanmin(drawn) == pytest.approx(errors.min(), rel=1e-12)
    assert np.nanmax(drawn) == pytest.approx(errors.max(), rel=1e-12)
    assert figure.axes[1].get_ylabel() == "final_error [µm]"  # the colour bar
