"""Shared fixtures: runs are cached per (scenario, overrides), since many tests read the
same paper cases."""

import pytest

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
