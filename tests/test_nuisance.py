"""Nuisance parameters: the offset of an output's sensor, fitted beside the model's
parameters and never a fault."""

import pytest

import ehsa
from tests import synthetic

OFFSETS = {"xj": 3e-6, "p12": -2e5}  # [m], [Pa]


def offset_record(seed: int):
    """The profile's record of a servo with more dynamic friction, read by sensors off
    by :data:`OFFSETS`."""
    record = synthetic.record({"friction.dynamic_force": 1500.0}, noise=1.0, seed=seed)
    for name, offset in OFFSETS.items():
        record.channels[name] = record.channels[name] + offset
    return record


def test_sensor_offsets_are_fitted_beside_the_friction():
    fit = synthetic.fit_file(
        {
            "friction.dynamic_force": {"min": 1000.0, "max": 1900.0, "start": 1300.0},
            "offsets.xj": {"min": -1e-5, "max": 1e-5},
            "offsets.p12": {"min": -1e6, "max": 1e6},
        },
        "local",
    )
    found = ehsa.identify(fit, measurement=offset_record(4))
    assert found.converged and found.chi2_per_point == pytest.approx(1.0, abs=0.1)
    truth = {"friction.dynamic_force": 1500.0, **{f"offsets.{k}": v for k, v in OFFSETS.items()}}
    for key, value in truth.items():
        estimate = found.parameters[key]
        assert estimate.identifiable and estimate.ci95[0] <= value <= estimate.ci95[1], key
    # the fitted output is what the sensor reads: the model's channel plus its offset
    assert found.output("xj") - found.record.sampled(found.result, ["xj"])["xj"] == pytest.approx(
        found.parameters["offsets.xj"].value
    )


def test_an_unfitted_offset_biases_the_friction():
    """Without the offset in the fit, the 3 µm of the position sensor pass for a change
    of the servo: the model cannot follow the record."""
    fit = synthetic.fit_file(
        {"friction.dynamic_force": {"min": 1000.0, "max": 1900.0, "start": 1300.0}}, "local"
    )
    found = ehsa.identify(fit, measurement=offset_record(4))
    assert found.chi2_per_point > 10


@pytest.mark.parametrize(
    "tables, message",
    [
        (
            {"parameters": {"offsets.dxj": {"min": -1.0, "max": 1.0}}},
            r"^parameters\.offsets\.dxj: the offset of a compared output's sensor \(the outputs: xj, p12\)$",
        ),
        (
            {
                "parameters": {"offsets.xj": {"min": -1e-5, "max": 1e-5}},
                "thresholds": {"offsets.xj": 1e-6},
            },
            r"^thresholds\.offsets\.xj: a sensor's offset is a nuisance, never a fault$",
        ),
    ],
)
def test_an_offset_is_of_an_output_and_never_a_fault(tables, message):
    fit = synthetic.fit_file({}, "local")
    fit.update(tables)
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_fit(fit)
