"""The contract of every entry point, fuzzed (Hypothesis): a result, or one line naming
what is at fault with a non-zero exit; never a traceback, a hang, a non-finite number
reported as a result, or a half-written folder (issue 21).

Hypothesis draws the inputs (``tests/fuzz_strategies.py``): scenario overrides, scenario,
sweep and fit files through the command line, records in every format the reader takes,
stepper calls, the explorer's HTTP API. Each property is bounded (a few dozen examples of
runs of a millisecond, on loops the suite compiles anyway) and derandomized, so that the
suite stays reproducible and short; ``--hypothesis-profile=fuzz-long`` draws many more
(CONTRIBUTING.md).
"""

import http.client
import io
import json
import math
import sys
import threading
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import ehsa
from tests import fuzz_strategies as fs

settings.register_profile(
    "fuzz",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("fuzz-long", parent=settings.get_profile("fuzz"), max_examples=2000)
#: The profile the suite runs with, unless ``--hypothesis-profile`` names another.
SHORT = settings.get_profile("fuzz")

QUICK = {"solver.duration": 1e-3}
#: The most steps a fuzzed run may make: a drawn step may ask for billions, which is a
#: valid scenario, not a test's to run.
MAX_STEPS = 20_000


def one_line(message: str) -> str:
    """``message``, checked to be one line of a refusal, not a traceback."""
    assert message.strip(), "an empty message"
    assert "\n" not in message.strip(), message
    assert "Traceback" not in message, message
    return message


def names_a_key(message: str, keys) -> bool:
    """Whether ``message`` names one of the ``keys`` given, its table, or the scenario key
    a constraint between keys asks to change (``solver.dt`` below the stability limit)."""
    given = {str(key) for key in keys} | {str(key).split(".")[0] for key in keys}
    quoted = {repr(str(key)) for key in keys}
    named = quoted | (given - {""}) | set(fs.SERVO_KEYS) | set(fs.MECHANISM_KEYS)
    return any(name in message for name in named) or message.startswith("overrides")


def finite_result(result) -> None:
    """A result reports only finite numbers: its traces and its metrics."""
    for name, trace in result.channels.items():
        assert np.all(np.isfinite(trace)), name
    for name, value in result.metrics.items():
        assert value is None or math.isfinite(value), (name, value)


# ------------------------------------------------------------ (a) overrides
@settings(SHORT, max_examples=150)
@given(
    preset=st.sampled_from(["pcomg2", "pcarg2-ls", "coulomb-oscillator"]),
    overrides=fs.overrides(fs.SERVO_KEYS + fs.MECHANISM_KEYS, max_size=4),
)
@example(preset="pcomg2", overrides={"friction.static_force": math.nan})
@example(preset="pcomg2", overrides={"friction": {"model": {"deeper": [1]}}})
def test_an_override_loads_a_scenario_or_is_one_line_naming_its_key(preset, overrides):
    try:
        scenario = ehsa.load_scenario(preset, overrides)
    except ehsa.ScenarioError as error:
        message = one_line(str(error))
        assert names_a_key(message, overrides), (message, overrides)
        return
    values = [v for table in scenario.to_dict().values() if isinstance(table, dict) for v in table.values()]
    numbers = [v for v in values if isinstance(v, float)]
    assert all(math.isfinite(v) for v in numbers), scenario.to_dict()
    assert ehsa.load_scenario(preset, overrides).to_toml() == scenario.to_toml()


@settings(SHORT, max_examples=60)
@given(overrides=fs.numeric_overrides(max_size=3))
def test_a_run_of_numbers_near_their_defaults_is_finite_or_one_line(overrides):
    try:
        scenario = ehsa.load_scenario("pcomg2", {**QUICK, **overrides})
    except ehsa.ScenarioError as error:
        assert names_a_key(one_line(str(error)), overrides), (str(error), overrides)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ehsa.StabilityWarning)
        try:
            result = ehsa.simulate(scenario)
        except ehsa.ScenarioError as error:
            one_line(str(error))
            return
    finite_result(result)
