"""Shared fixtures: runs are cached per (scenario, overrides), since many tests read the
same paper cases."""

import functools

import pytest

import ehsa


@functools.cache
def _simulate(source: str, overrides: tuple) -> "ehsa.Result":
    return ehsa.simulate(ehsa.load_scenario(source, dict(overrides)))


@pytest.fixture(scope="session")
def run():
    """``run(source, overrides=None)``: the cached result of a scenario."""

    def run(source: str, overrides: dict | None = None):
        return _simulate(source, tuple((overrides or {}).items()))

    return run


#: Keep every step in the traces.
EVERY_STEP = {"solver.output_dt": 1e-6}
