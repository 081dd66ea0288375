"""A fleet of records identified into one Parquet table: local cores and a Dask cluster,
resumable, the folder the fleet's own; and the identify command."""

import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import ehsa
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")

FAULTS = {
    "healthy.csv": {},
    "magnet.csv": {"degradation.torque_motor_loss": 0.2},
    "seals.csv": {"degradation.friction_growth": 0.5},
}
FIT = """scenario = "pcomg2"
[inputs]
command = "com"
load = "fr"
[outputs]
xj = 2e-7
p12 = 5e4
[parameters]
"degradation.torque_motor_loss" = { min = 0.0, max = 0.6, start = 0.0 }
"degradation.friction_growth" = { min = -0.5, max = 1.5, start = 0.0 }
[optimizer]
method = "local"
[thresholds]
"degradation.torque_motor_loss" = 0.1
"degradation.friction_growth" = 0.2
"""


@pytest.fixture(scope="module")
def fleet_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fleet")
    for seed, (name, truth) in enumerate(FAULTS.items()):
        record = synthetic.record(truth, noise=1.0, seed=seed)
        pacsv.write_csv(pa.table({"t": record.t, **record.channels}), folder / name)
    (folder / "fit.toml").write_text(FIT)
    return folder


def rows(table: Path) -> list[dict]:
    return pq.read_table(table).to_pylist()


def test_a_fleet_fills_one_row_per_record_and_isolates_the_faults(fleet_files, tmp_path):
    plan = ehsa.fleet(fleet_files / "fit.toml", str(fleet_files / "*.csv"))
    table = ehsa.identify_fleet(plan, tmp_path / "out", workers=2)
    assert table.name == "identified.parquet"
    found = {Path(r["file"]).name: r for r in rows(table)}
    assert set(found) == set(FAULTS) and all(r["status"] == "ok" for r in found.values())
    for name, truth in FAULTS.items():
        for key in ("degradation.torque_motor_loss", "degradation.friction_growth"):
            assert found[name][f"{key}.exceeded"] == (key in truth), (name, key)
            said = (
                ("fault" if key in truth else "healthy")
                if found[name][f"{key}.identifiable"]
                else "inconclusive"
            )
            assert found[name][f"{key}.verdict"] == said, (name, key)  # a verdict only where identifiable
            assert key not in truth or said == "fault", (name, key)  # every fault found
            assert found[name][key] == pytest.approx(
                truth.get(key, 0.0), abs=4 * found[name][f"{key}.std"] + 1e-9
            )
    again = ehsa.identify_fleet(plan, tmp_path / "out", workers=1, resume=True)  # nothing left to do
    assert rows(again) == rows(table)
    with pytest.raises(ehsa.ScenarioError, match="holds this fleet already; resume it"):
        ehsa.identify_fleet(plan, tmp_path / "out", workers=1)
    other = ehsa.fleet(fleet_files / "fit.toml", [fleet_files / "healthy.csv"])
    with pytest.raises(ehsa.ScenarioError, match=r"holds another fleet's results \(not the same: records\)"):
        ehsa.identify_fleet(other, tmp_path / "out", workers=1, resume=True)


def test_a_record_that_cannot_be_fitted_is_a_row_with_its_reason(fleet_files, tmp_path):
    broken = tmp_path / "broken.csv"
    broken.write_text("t,com\n0,0\n0,1\n")
    plan = ehsa.fleet(fleet_files / "fit.toml", [fleet_files / "healthy.csv", broken])
    found = rows(ehsa.identify_fleet(plan, tmp_path / "out", workers=1))
    assert [r["status"] for r in found] == ["ok", "invalid"]
    assert "must increase strictly" in found[1]["message"] and found[1]["degradation.friction_growth"] is None


def test_a_record_that_fails_unforeseen_is_a_row_and_the_fleet_goes_on(fleet_files, tmp_path, monkeypatch):
    """Any failure of one record, not only a refusal, is its row: the fleet completes
    (and so can be resumed) instead of aborting on that record every time."""
    from ehsa.health import fleet

    fitted = fleet.identify

    def failing(fit, measurement):
        if Path(measurement).name == "magnet.csv":
            raise RuntimeError("the solver lost its way")
        return fitted(fit, measurement=measurement)

    monkeypatch.setattr(fleet, "identify", failing)
    plan = ehsa.fleet(fleet_files / "fit.toml", [fleet_files / "healthy.csv", fleet_files / "magnet.csv"])
    found = rows(ehsa.identify_fleet(plan, tmp_path / "out", workers=1))
    assert [r["status"] for r in found] == ["ok", "failed"]
    assert "RuntimeError: the solver lost its way" in found[1]["message"]


def test_a_dask_cluster_gives_the_local_table(fleet_files, tmp_path):
    """A real scheduler and a worker process on 127.0.0.1, started here."""
    from distributed import LocalCluster

    plan = ehsa.fleet(fleet_files / "fit.toml", [fleet_files / "healthy.csv", fleet_files / "magnet.csv"])
    local = rows(ehsa.identify_fleet(plan, tmp_path / "local", workers=1))
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = rows(ehsa.identify_fleet(plan, tmp_path / "dask", scheduler=cluster.scheduler_address))
    assert remote == local


def test_ehsa_identify_writes_the_fit_and_refuses_another_into_its_folder(fleet_files, tmp_path):
    fit = tmp_path / "fit.toml"
    fit.write_text(f'measurement = "{fleet_files / "magnet.csv"}"\n' + FIT)
    out = tmp_path / "out"
    done = subprocess.run(
        [str(EHSA), "identify", str(fit), "--out", str(out)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert "degradation.torque_motor_loss: FAULT" in done.stdout
    assert "degradation.friction_growth: healthy" in done.stdout
    assert {p.name for p in out.iterdir()} == {
        ".lock",  # held while it fits and writes
        "fit.json",
        "identified.toml",
        "command.csv",
        "load.csv",
        "fit.png",
        "report.md",
    }
    other = subprocess.run(
        [str(EHSA), "identify", str(fit), "--out", str(out), "--set", "outputs.xj=3e-7"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert other.returncode == 2 and "holds another identification's results" in other.stderr
    assert other.stderr.count("\n") == 1 and other.stdout == ""


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ('"degradation.friction_growth" = { min = -0.5', '"degradation.friction_growth" = { min = 2.0'),
            "min = 2.0, max = 1.5: min must be below max",
        ),
        (("xj = 2e-7", "xj = 0.0"), r"outputs\.xj = 0\.0: the noise σ must be a finite number > 0"),
        (("xj = 2e-7", "pos = 2e-7"), r"outputs\.pos: not a channel"),
        (
            ('"degradation.torque_motor_loss" = 0.1', '"servovalve.flow_gain" = 0.1'),
            r"thresholds\.servovalve\.flow_gain: not a fitted parameter",
        ),
        (('method = "local"', 'method = "newton"'), r"optimizer\.method = 'newton'"),
        (
            ("[optimizer]", '"degradation.magnet" = { min = 0.0, max = 1.0 }\n[optimizer]'),
            r"parameters\.degradation\.magnet: unknown key 'magnet' of \[degradation\]",
        ),
        (("[inputs]", "[inputs]\nspeed = 'dxj'"), r"inputs\.speed: unknown key"),
    ],
)
def test_a_bad_fit_file_is_one_line(fleet_files, tmp_path, edit, message):
    fit = tmp_path / "fit.toml"
    fit.write_text(f'measurement = "{fleet_files / "magnet.csv"}"\n' + FIT.replace(*edit))
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_fit(fit)
    done = subprocess.run(
        [str(EHSA), "identify", str(fit), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and not (tmp_path / "o").exists()


def test_fleet_options_need_a_fleet(fleet_files, tmp_path):
    done = subprocess.run(
        [str(EHSA), "identify", str(fleet_files / "fit.toml"), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 2 and "--workers: only with --measurements" in done.stderr
    nothing = subprocess.run(
        [
            str(EHSA),
            "identify",
            str(fleet_files / "fit.toml"),
            "--measurements",
            str(tmp_path / "*.csv"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert (
        nothing.returncode == 2
        and "--measurements = " in nothing.stderr
        and "no file matches" in nothing.stderr
    )


def test_the_worked_example_finds_what_made_its_record(tmp_path):
    """examples/identify/: the record of make_record.py's servo, in the bench's units."""
    example = Path(__file__).resolve().parents[1] / "examples" / "identify"
    found = ehsa.identify(example / "fit.toml")
    truth = {
        "friction.dynamic_force": 1650.0,
        "degradation.torque_motor_loss": 0.12,
        "actuator.viscous_coefficient": 1000.0,
    }
    for key, value in truth.items():
        low, high = found.parameters[key].ci95
        assert low <= value <= high and found.parameters[key].identifiable, key
    assert found.converged and found.chi2_per_point == pytest.approx(1.0, abs=0.1)
    assert found.diagnosis["degradation.torque_motor_loss"]["exceeded"]
    assert not found.diagnosis["friction.dynamic_force"]["exceeded"]
