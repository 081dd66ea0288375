"""Outputs carry their provenance and appear whole or not at all."""

import io
import json
import tomllib

import numpy as np
import pytest

import ehsa
from ehsa._io import write_atomically


def test_csv_holds_the_traces_and_its_sidecar_the_version_and_the_resolved_scenario(tmp_path, run):
    r = run("pcarg2-ls")
    path = r.to_csv(tmp_path / "traces.csv")
    described = json.loads((tmp_path / "traces.csv.json").read_text())
    assert described["ehsa_version"] == ehsa.__version__ and described["source"] == "pcarg2-ls"
    assert described["scenario"] == r.scenario.to_dict()
    assert described["traces"]["p12"] == {"unit": "Pa", "description": "differential pressure P12"}
    assert described["metrics"]["rest_time"] == {"value": r.metrics["rest_time"], "unit": "s"}
    header, *rows = path.read_text().splitlines()
    names = header.split(",")
    assert names == ["t", "com", "xj", "dxj", "xs", "p12", "qj", "cor", "fr", "fatt", "ff"]
    data = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",")
    for column, name in zip(data.T, names):
        assert np.array_equal(column, getattr(r, name)), name


def test_pandas_reads_the_trace_csv_without_options(tmp_path, run):
    import pandas

    r = run("pcomg2", {"actuator.fluid": "compressible"})
    frame = pandas.read_csv(r.to_csv(tmp_path / "traces.csv"))
    assert list(frame.columns) == list(r.channels)
    for name in r.channels:
        assert np.array_equal(frame[name].to_numpy(), r.channels[name]), name


def test_png_carries_the_version_and_the_resolved_scenario(tmp_path, run):
    from PIL import Image

    r = run("pcomg2")
    r.plot(tmp_path / "fig.png")
    info = Image.open(tmp_path / "fig.png").info
    assert info["Software"] == f"ehsa {ehsa.__version__}"
    provenance, toml = info["Description"].split("resolved scenario:\n")
    assert provenance.startswith(f"ehsa {ehsa.__version__}\nscenario: pcomg2")
    assert tomllib.loads(toml) == r.scenario.to_dict()


def test_a_failed_write_leaves_nothing(tmp_path):
    def half_write(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_atomically(tmp_path / "out.csv", half_write)
    assert list(tmp_path.iterdir()) == []


def test_a_rewrite_replaces_the_file_whole(tmp_path, run):
    r = run("pcomg2")
    first = r.to_csv(tmp_path / "x.csv").read_text()
    second = r.to_csv(tmp_path / "x.csv").read_text()
    assert first == second
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv", "x.csv.json"]


def test_outputs_get_the_usual_permissions(tmp_path, run):
    import os

    mask = os.umask(0o022)
    try:
        path = run("pcomg2").to_csv(tmp_path / "x.csv")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644


def test_the_traces_as_a_frame(run):
    r = run("pcomg2")
    frame = r.to_frame()
    assert list(frame.columns) == [name for name in r.channels if name != "t"]
    assert np.array_equal(frame.index.to_numpy(), r.t) and frame.index.name == "t"
    assert np.array_equal(frame["xj"].to_numpy(), r.xj)
    assert frame.attrs["ehsa_version"] == ehsa.__version__ and frame.attrs["scenario"] == r.scenario.to_dict()
