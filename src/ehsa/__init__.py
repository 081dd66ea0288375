"""ehsa: simulation of aerospace electro-hydraulic servo-actuators with dry friction.

The public API::

    import ehsa
    ehsa.presets()                                  # built-in scenario names
    scenario = ehsa.load_scenario("pcomg2", {"friction.model": "hyperviscous"})
    result = ehsa.simulate(scenario)                # traces, metrics, to_csv(), plot()
    ehsa.simulate_many([scenario, ...])             # metrics of many runs, in parallel
    ehsa.run_sweep(ehsa.load_sweep("sweep.toml"), "out")   # out/runs.parquet

Heavy modules (numba, pydantic, matplotlib) are imported on first use, so that the
command line starts fast.
"""

from importlib import import_module
from importlib.metadata import version

from .errors import ScenarioError, StabilityWarning

__version__ = version("ehsa")

_LAZY = {
    "presets": "ehsa.scenario",
    "load_scenario": "ehsa.scenario",
    "Scenario": "ehsa.scenario",
    "simulate": "ehsa.simulation",
    "simulate_many": "ehsa.simulation",
    "load_sweep": "ehsa.sweep",
    "run_sweep": "ehsa.sweep",
    "Result": "ehsa.result",
}

__all__ = ["ScenarioError", "StabilityWarning", "__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ehsa' has no attribute {name!r}")
