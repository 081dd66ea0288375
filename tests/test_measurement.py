"""Measured records in (CSV, Parquet, MAT v5 and v7.3), each fault one clear line, and the
model replayed on a record."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
import scipy.io

import ehsa
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")

T = np.array([0.0, 1e-4, 3e-4, 4e-4, 7e-4])  # non-uniform
POSITION_MM = np.array([0.0, 0.1, 0.25, 0.3, 0.31])


def write_csv(path: Path, columns: dict) -> Path:
    pacsv.write_csv(pa.table(columns), path)
    return path


def test_csv_columns_map_to_channels_with_their_scale(tmp_path):
    path = write_csv(
        tmp_path / "bench.csv", {"time": T, "pos_mm": POSITION_MM, "com": POSITION_MM * 1e-3, "other": T}
    )
    record = ehsa.read_measurement(path, {"t": "time", "xj": {"name": "pos_mm", "scale": 1e-3}})
    assert np.array_equal(record.t, T)  # the sampling as it was, non-uniform
    assert np.allclose(record["xj"], POSITION_MM * 1e-3, rtol=1e-15)
    assert set(record.channels) == {"xj", "com"}  # columns not named as channels are left
    assert record.columns == {"t": "time", "xj": "pos_mm", "com": "com"}


def test_parquet_and_mat_files_read_the_same(tmp_path):
    columns = {"t": T, "xj": POSITION_MM * 1e-3, "com": POSITION_MM * 1e-3}
    pq.write_table(pa.table(columns), tmp_path / "r.parquet")
    scipy.io.savemat(tmp_path / "r5.mat", {key: value.reshape(-1, 1) for key, value in columns.items()})
    scipy.io.savemat(tmp_path / "struct.mat", {"run": columns})
    write_csv(tmp_path / "r.csv", columns)
    reference = ehsa.read_measurement(tmp_path / "r.csv")
    for name, mapping in (
        ("r.parquet", None),
        ("r5.mat", None),
        ("struct.mat", {c: f"run.{c}" for c in columns}),
    ):
        record = ehsa.read_measurement(tmp_path / name, mapping)
        assert record.digest == reference.digest, name


def write_mat73(path: Path, columns: dict) -> Path:
    """A MATLAB v7.3 file: HDF5 with MATLAB's 512-byte header, column vectors stored 1×N."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as content:
        for key, value in columns.items():
            content.create_dataset(key, data=value.reshape(1, -1))
            content[key].attrs["MATLAB_class"] = np.bytes_("double")
    header = (
        b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 14 00:00:00 2026 HDF5 schema 1.00 ."
    )
    with path.open("r+b") as raw:
        raw.write(header.ljust(116) + b"\0" * 8 + b"\x00\x02" + b"IM")
    return path


def test_a_mat_v73_file_is_read_through_h5py(tmp_path):
    path = write_mat73(tmp_path / "r73.mat", {"t": T, "xj": POSITION_MM * 1e-3})
    with pytest.raises(NotImplementedError):
        scipy.io.loadmat(path)  # it is a real v7.3 file for scipy
    record = ehsa.read_measurement(path)
    assert np.array_equal(record.t, T) and np.array_equal(record["xj"], POSITION_MM * 1e-3)


def test_a_mat_v73_file_without_h5py_names_the_extra(tmp_path, monkeypatch):
    path = write_mat73(tmp_path / "r73.mat", {"t": T, "xj": POSITION_MM * 1e-3})
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(ehsa.ScenarioError, match=r"needs h5py \(pip install 'ehsa\[mat\]'\)"):
        ehsa.read_measurement(path)


@pytest.mark.parametrize(
    ("columns", "options", "message"),
    [
        (
            {"t": [0.0, 1e-4, 1e-4], "xj": [0.0, 1.0, 2.0]},
            {},
            r"column 't' \(t\) must increase strictly; row 3 \(0\.0001\) follows 0\.0001",
        ),
        (
            {"t": [0.0, 1e-4, 2e-4], "xj": [0.0, float("nan"), 2.0]},
            {},
            r"column 'xj' \(xj\) is nan at row 2 \(drop_nan = true drops such rows\)",
        ),
        ({"t": [0.0, float("inf"), 2e-4], "xj": [0.0, 1.0, 2.0]}, {}, r"column 't' \(t\) is inf at row 2"),
        ({"t": [0.0, 1e-4, 2e-4], "xj": ["0", "x", "1"]}, {}, r"column 'xj', row 2: 'x' is not a number"),
        ({"time": [0.0, 1e-4]}, {}, r"no time column 't' \(map it with columns\.t; the file has time\)"),
        (
            {"t": [0.0, 1e-4]},
            {"columns": {"xj": "pos"}},
            r"columns\.xj = 'pos' is not a column of the file \(it has t\)",
        ),
        (
            {"t": [0.0, 1e-4]},
            {"columns": {"position": "t"}},
            r"columns\.position: 'position' is not a channel \(allowed: t, com, xj",
        ),
        (
            {"t": [0.0, 1e-4]},
            {"columns": {"xj": {"name": "t", "scale": 0}}},
            r"columns\.xj\.scale = 0: must be a finite number other than 0",
        ),
        (
            {"t": [0.0, 1e-4]},
            {"columns": {"xj": {"name": "t", "gain": 2}}},
            r"columns\.xj\.gain: unknown key \(allowed: name, scale\)",
        ),
        ({"t": [0.0]}, {}, r"needs at least two rows of data, it has 1"),
        (
            {"t": [0.0, 1e-4], "xj": [1e300, 1.0]},
            {"columns": {"xj": {"name": "xj", "scale": 1e10}}},
            r"columns\.xj\.scale = 10000000000\.0 makes row 1's 1e\+300 overflow \(must keep every value finite\)",
        ),
        (
            {"t": [0.0, 1e-4]},
            {"columns": {"xj": " "}},
            r"columns\.xj = ' ': must be a column name or \{name = COLUMN, scale = FACTOR\}",
        ),
    ],
)
def test_each_fault_is_one_line_naming_the_column_and_row(tmp_path, columns, options, message):
    path = write_csv(tmp_path / "bad.csv", columns)
    with pytest.raises(ehsa.ScenarioError, match=message) as raised:
        ehsa.read_measurement(path, **options)
    text = str(raised.value)
    assert "\n" not in text and ("bad.csv" in text or text.startswith("columns."))  # the file, or the option


def test_drop_nan_drops_the_rows_that_hold_one(tmp_path):
    path = write_csv(
        tmp_path / "gaps.csv", {"t": [0.0, 1e-4, 2e-4, 3e-4], "xj": [0.0, float("nan"), 2.0, 3.0]}
    )
    record = ehsa.read_measurement(path, drop_nan=True)
    assert np.array_equal(record.t, [0.0, 2e-4, 3e-4]) and np.array_equal(record["xj"], [0.0, 2.0, 3.0])


def write_table(path: Path, names: list[str], columns: list) -> Path:
    """A CSV or Parquet file whose column names may repeat or be empty."""
    table = pa.Table.from_arrays([pa.array(np.asarray(c, float)) for c in columns], names=names)
    if path.suffix == ".csv":
        pacsv.write_csv(table, path)
    else:
        pq.write_table(table, path)
    return path


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_repeated_or_empty_column_name_is_ignored_unless_read(tmp_path, suffix):
    """Columns the record does not read may repeat a name or have none; a read column
    that repeats its name is one line naming it, where it is and how to choose."""
    xj = POSITION_MM * 1e-3
    plain = ehsa.read_measurement(write_table(tmp_path / f"plain{suffix}", ["t", "xj"], [T, xj]))
    odd = write_table(tmp_path / f"odd{suffix}", ["t", "note", "", "xj", "note", ""], [T, T, T, xj, T, T])
    assert ehsa.read_measurement(odd).digest == plain.digest
    twice = write_table(tmp_path / f"twice{suffix}", ["t", "xj", "pos", "xj"], [T, xj, xj, xj])
    message = (
        rf"^measurement '.*twice\{suffix}': 2 columns are named 'xj' \(columns 2, 4\), the name "
        r"the channel xj reads; rename them in the file, or map xj to another column with columns\.xj$"
    )
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.read_measurement(twice)
    assert np.array_equal(ehsa.read_measurement(twice, {"xj": "pos"})["xj"], xj)  # the way out it names
    with pytest.raises(ehsa.ScenarioError, match=r"2 columns are named 't' \(columns 1, 2\)"):
        ehsa.read_measurement(write_table(tmp_path / f"times{suffix}", ["t", "t"], [T, T]))


def test_names_compare_without_the_blanks_around_them(tmp_path):
    path = tmp_path / "spaced.csv"
    path.write_text("t, com , xj\n0, 0.0, 0.5\n1e-4, 1e-3, 0.25\n")
    record = ehsa.read_measurement(path)
    assert set(record.channels) == {"com", "xj"} and np.array_equal(record["xj"], [0.5, 0.25])
    assert np.array_equal(ehsa.read_measurement(path, {"xj": " com"})["xj"], [0.0, 1e-3])


def test_a_mat_v73_file_reads_only_its_numbers_and_each_name_once(tmp_path):
    """MATLAB v7.3 stores text as uint16 (class char) and an empty array as its
    dimensions: neither is a column. A dataset named ``run.xj`` and the field ``xj``
    of a struct ``run`` are two columns of one name."""
    import h5py

    path = write_mat73(tmp_path / "r73.mat", {"t": T, "xj": POSITION_MM * 1e-3})
    with h5py.File(path, "r+") as content:
        content.create_dataset("com", data=np.frombuffer(b"label", np.uint8).astype(np.uint16).reshape(1, -1))
        content["com"].attrs["MATLAB_class"] = np.bytes_("char")
        content.create_dataset("p12", data=np.array([1, 0], np.uint64))
        content["p12"].attrs["MATLAB_class"] = np.bytes_("double")
        content["p12"].attrs["MATLAB_empty"] = np.uint8(1)
        content.create_dataset("run.xj", data=T.reshape(1, -1))
        content.create_dataset("run/xj", data=T.reshape(1, -1))
    assert T.size == 5 and set(ehsa.read_measurement(path).channels) == {"xj"}
    with pytest.raises(ehsa.ScenarioError, match=r"2 columns are named 'run\.xj', the name the channel xj"):
        ehsa.read_measurement(path, {"xj": "run.xj"})


def test_a_fleet_writes_a_row_for_a_record_with_an_ambiguous_column(tmp_path):
    """A fleet runs through a record whose read column repeats its name (a row with
    the reason) and fits one whose unread columns do."""
    record = synthetic.record({"friction.dynamic_force": 1400.0})
    channels = [record.t, *record.channels.values()]
    names = ["t", *record.channels]
    write_table(tmp_path / "odd.csv", [*names, "note", "", "note"], [*channels, record.t, record.t, record.t])
    write_table(tmp_path / "twice.csv", [*names, "xj"], [*channels, record["xj"]])
    fit = synthetic.fit_file(
        {"friction.dynamic_force": {"min": 300.0, "max": 1990.0, "start": 1300.0}}, "local"
    )
    plan = ehsa.fleet(fit, [tmp_path / "odd.csv", tmp_path / "twice.csv"])
    rows = {
        Path(r["file"]).name: r
        for r in pq.read_table(ehsa.identify_fleet(plan, tmp_path / "out", 1)).to_pylist()
    }
    assert rows["odd.csv"]["status"] == "ok"
    assert rows["odd.csv"]["friction.dynamic_force"] == pytest.approx(1400.0, rel=1e-6)
    assert rows["twice.csv"]["status"] == "invalid"
    assert "2 columns are named 'xj' (columns 4, 6)" in rows["twice.csv"]["message"]


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("a.txt", "t,xj\n0,0\n", r"unknown format '\.txt' \(allowed: \.csv, \.parquet, \.mat\)"),
        ("semi.csv", "t;xj\n0;0\n1;1\n", r"its columns must be separated by commas"),
        ("broken.parquet", "not parquet", r"not a readable Parquet file"),
        ("broken.mat", "not a mat file", r"not a readable MAT file"),
    ],
)
def test_unreadable_files_are_one_line(tmp_path, name, content, message):
    (tmp_path / name).write_text(content)
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.read_measurement(tmp_path / name)
    with pytest.raises(ehsa.ScenarioError, match="no such file"):
        ehsa.read_measurement(tmp_path / "missing.csv")


# ------------------------------------------------------------------- replay
@pytest.fixture(scope="module")
def own_record():
    return synthetic.record()


def test_the_model_replayed_on_its_own_record_has_no_error(own_record):
    done = ehsa.replay(synthetic.driven(), own_record)
    assert done.rms == {"xj": 0.0, "p12": 0.0} and done.max_error == {"xj": 0.0, "p12": 0.0}
    assert len(done.segments) == 3  # the holds after the steps and the ramp
    for segment in done.segments:
        assert (
            segment.measured_rest == segment.model_rest and segment.start < segment.model_rest < segment.end
        )
        assert segment.measured_final_error == segment.model_final_error


def test_a_non_uniform_record_is_compared_at_its_own_times():
    """A record sampled at 0.1 and 0.2 ms by turns: the model, driven by the command as
    sampled and interpolated linearly (as the truth was), is read at the record's own
    times."""
    keep = np.flatnonzero(np.arange(synthetic.TIMES.size) % 3 != 1)
    times = synthetic.TIMES[keep]
    command, load = synthetic.profile(times)
    truth = ehsa.simulate(
        synthetic.driven(
            {
                "command.times": times.tolist(),
                "command.values": command.tolist(),
                "load.times": times.tolist(),
                "load.values": load.tolist(),
            }
        )
    )
    channels = {name: truth.channels[name][keep] for name in ("com", "fr", "xj", "p12")}
    sparse = ehsa.Measurement("sparse", truth.t[keep], channels, {name: name for name in channels})
    assert set(np.round(np.diff(sparse.t), 9)) == {1e-4, 2e-4}
    done = ehsa.replay(synthetic.driven(), sparse, hold="linear")
    assert done.max_error == {"xj": 0.0, "p12": 0.0}


def test_a_replay_shows_the_friction_of_a_wrong_model(own_record):
    done = ehsa.replay(synthetic.driven({"friction.dynamic_force": 2000.0}), own_record)
    assert done.rms["xj"] > 1e-7 and done.rms["p12"] > 5e4  # more friction: visibly another servo
    assert all(s.model_final_error != s.measured_final_error for s in done.segments)


def test_ehsa_replay_writes_its_figure_and_tables(own_record, tmp_path):
    path = write_csv(tmp_path / "rec.csv", {"t": own_record.t, **own_record.channels})
    out = tmp_path / "out"
    done = subprocess.run(
        [str(EHSA), "replay", "pcomg2", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert {p.name for p in out.iterdir()} >= {"replay.png", "errors.csv", "segments.csv", "model.csv"}
    header, *rows = (out / "errors.csv").read_text().splitlines()
    assert header == "channel,unit,rms,max" and [r.split(",")[0] for r in rows] == ["xj", "p12"]
    bad = subprocess.run(
        [str(EHSA), "replay", "pcomg2", str(tmp_path / "nope.csv")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no such file" in bad.stderr
