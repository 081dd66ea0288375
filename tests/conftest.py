"""Shared fixtures: runs are cached per (scenario, overrides), since many tests read the
same paper cases."""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from hypothesis.database import DirectoryBasedExampleDatabase

import ehsa

_RESULTS: dict[tuple[str, str], "ehsa.Result"] = {}


@pytest.fixture(scope="session")
def run():
    """``run(source, overrides=None)``: the cached result of a scenario."""

    def run(source: str, overrides: dict | None = None):
        key = (source, repr(list((overrides or {}).items())))
        if key not in _RESULTS:
            _RESULTS[key] = ehsa.simulate(ehsa.load_scenario(source, overrides))
        return _RESULTS[key]

    return run


#: Keep every step in the traces.
EVERY_STEP = {"solver.output_dt": 1e-6}


# The fuzz suite's profiles (tests/test_fuzz.py). "ehsa-fuzz", the default: derandomized,
# so that every run draws the same examples, with no example database and no deadline
# (a run may compile a loop). "ehsa-fuzz-long" (--hypothesis-profile=ehsa-fuzz-long):
# random draws, the failures kept in .hypothesis/ to be replayed first; with
# EHSA_FUZZ_SCALE=N each property draws N times its examples.
settings.register_profile(
    "ehsa-fuzz",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile(
    "ehsa-fuzz-long",
    settings.get_profile("ehsa-fuzz"),
    derandomize=False,
    database=DirectoryBasedExampleDatabase(Path(__file__).parents[1] / ".hypothesis" / "examples"),
)
settings.load_profile("ehsa-fuzz")  # pytest's --hypothesis-profile, read after this, overrides it
