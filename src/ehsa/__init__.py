"""ehsa: simulation of aerospace electro-hydraulic servo-actuators with dry friction.

The public API::

    import ehsa
    ehsa.presets()                                  # built-in scenario names
    scenario = ehsa.load_scenario("pcomg2", {"friction.model": "hyperviscous"})
    result = ehsa.simulate(scenario)                # traces, metrics, to_csv(), plot()
    ehsa.simulate_many([scenario, ...])             # many runs, in parallel
    ehsa.run_sweep(ehsa.load_sweep("sweep.toml"), "out")   # out/runs.parquet
    ehsa.bode(scenario, 1e-5, [1, 10, 100])         # and compare, convergence, friction_map…
    ehsa.replay(scenario, "bench.csv")              # the model on a measured record
    ehsa.identify("fit.toml")                       # parameters, intervals, diagnosis
    ehsa.Stepper(scenario).advance(0.01, com=1e-4)  # resumable, for a loop around it

Every name below is imported on first use (numba, pydantic and matplotlib are heavy),
so that the command line starts fast.
"""

from importlib import import_module

from .errors import ScenarioError, StabilityWarning

#: Each public name and the module it lives in.
_LAZY = {
    "presets": "ehsa.scenario",
    "load_scenario": "ehsa.scenario",
    "reference_scenario": "ehsa.scenario",
    "Scenario": "ehsa.scenario",
    "MechanismScenario": "ehsa.scenario",
    "simulate": "ehsa.simulation",
    "simulate_many": "ehsa.simulation",
    "Result": "ehsa.result",
    "METRICS": "ehsa.metrics",
    "linear_system": "ehsa.linear",
    "bode": "ehsa.studies",
    "Bode": "ehsa.studies",
    "compare": "ehsa.studies",
    "Comparison": "ehsa.studies",
    "convergence": "ehsa.studies",
    "ConvergenceRow": "ehsa.studies",
    "Deviation": "ehsa.studies",
    "friction_map": "ehsa.studies",
    "FrictionMap": "ehsa.studies",
    "valve_curves": "ehsa.studies",
    "ValveCurves": "ehsa.studies",
    "load_sweep": "ehsa.sweep",
    "run_sweep": "ehsa.sweep",
    "read_traces": "ehsa.sweep",
    "Sweep": "ehsa.sweep",
    "SweepTable": "ehsa.sweep",
    "read_measurement": "ehsa.measurement",
    "Measurement": "ehsa.measurement",
    "replay": "ehsa.records",
    "Replay": "ehsa.records",
    "identify": "ehsa.health.identification",
    "load_fit": "ehsa.health.fitfile",
    "Fit": "ehsa.health.fitfile",
    "Identification": "ehsa.health.identification",
    "Estimate": "ehsa.health.uncertainty",
    "fleet": "ehsa.health.fleet",
    "Fleet": "ehsa.health.fleet",
    "identify_fleet": "ehsa.health.fleet",
    "diagnose": "ehsa.health.diagnosis",
    "load_diagnosis": "ehsa.health.diagnosis",
    "Diagnosis": "ehsa.health.diagnosis",
    "Stepper": "ehsa.stepper",
    "Outputs": "ehsa.stepper",
}

__all__ = ["ScenarioError", "StabilityWarning", "__version__", *_LAZY]


def __getattr__(name: str):
    if name == "__version__":
        from importlib.metadata import version

        return version("ehsa")
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ehsa' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
