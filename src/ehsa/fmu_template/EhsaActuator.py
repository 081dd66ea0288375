"""ehsa's servo-actuator as an FMI 2.0 co-simulation slave (pythonfmu), written into the
FMU by ``ehsa export-fmu``: the resolved scenario beside it in the FMU's resources, every
numeric key a parameter by its dotted name, ``com`` [m] and ``fr`` [N] in, the traces'
channels out, stepped by :class:`ehsa.Stepper` at the scenario's ``solver.dt``.

The host needs a Python environment with ehsa (and pythonfmu) installed.
"""

import json
import math
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

import ehsa

SCENARIO_FILE = "scenario.toml"
INTERFACE_FILE = "interface.json"


class UnitReal(Real):
    """A Real with its unit (FMI 2.0: the ``unit`` attribute of its ``Real`` element)."""

    def __init__(self, *args, unit: str = "", **kwargs):
        super().__init__(*args, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        element = super().to_xml()
        if self.unit:
            element[0].set("unit", self.unit)
        return element


class EhsaActuator(Fmi2Slave):
    author = "ehsa"
    description = "ehsa electro-hydraulic servo-actuator with dry friction"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        folder = Path(self.resources)
        self._scenario = ehsa.load_scenario(folder / SCENARIO_FILE)
        interface = json.loads((folder / INTERFACE_FILE).read_text())
        self.version = ehsa.__version__
        described = [*interface["parameters"], *interface["outputs"]]
        self._units = sorted({"m", "N"} | {v["unit"] for v in described if v["unit"]})
        self._parameters = {p["key"]: p["start"] for p in interface["parameters"]}
        self._values = dict.fromkeys(("com", "fr", *[o["name"] for o in interface["outputs"]]), 0.0)
        self._values.update(interface["initial"])
        self._stepper = None
        for p in interface["parameters"]:
            whole = isinstance(p["start"], int)
            self.register_variable(
                (Integer if whole else UnitReal)(
                    p["key"],
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    description=p["description"],
                    **({} if whole else {"unit": p["unit"]}),
                    getter=lambda key=p["key"]: self._parameters[key],
                    setter=lambda value, key=p["key"]: self._parameters.__setitem__(key, value),
                ),
                nested=False,
            )
        inputs = (("com", "m", "commanded jack position"), ("fr", "N", "external load"))
        for name, unit, description in inputs:
            self.register_variable(
                UnitReal(
                    name,
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous,
                    description=description,
                    unit=unit,
                    getter=lambda name=name: self._values[name],
                    setter=lambda value, name=name: self._values.__setitem__(name, value),
                ),
                nested=False,
            )
        for o in interface["outputs"]:
            self.register_variable(
                UnitReal(
                    o["name"],
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    initial=Fmi2Initial.exact,
                    description=o["description"],
                    unit=o["unit"],
                    getter=lambda name=o["name"]: self._values[name],
                ),
                nested=False,
            )

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        units = Element("UnitDefinitions")
        for unit in self._units:
            SubElement(units, "Unit", {"name": unit})
        position = [child.tag for child in root].index("CoSimulation") + 1
        root.insert(position, units)
        return root

    def exit_initialization_mode(self):
        changed = {key: value for key, value in self._parameters.items() if value != self._start(key)}
        try:
            self._stepper = ehsa.Stepper(self._scenario.updated(changed) if changed else self._scenario)
        except ehsa.ScenarioError as error:  # the parameters set make no valid scenario
            self.log(str(error), Fmi2Status.error)
            raise
        self._publish(self._stepper.advance(0.0, com=self._values["com"], fr=self._values["fr"]))

    def _start(self, key):
        table, name = key.split(".")
        return getattr(getattr(self._scenario, table), name)

    def do_step(self, current_time, step_size):
        stepper = self._stepper
        if not math.isclose(current_time, stepper.t, rel_tol=1e-12, abs_tol=1e-3 * stepper.dt):
            self.log(
                f"communication point {current_time!r} s: the FMU stands at {stepper.t!r} s "
                "(it steps forward from where it stands)",
                Fmi2Status.error,
            )
            return False
        steps = step_size / stepper.dt
        if not math.isclose(steps, round(steps), rel_tol=1e-9) or round(steps) < 1:
            self.log(
                f"communication step {step_size!r} s: must be a whole multiple of solver.dt = "
                f"{stepper.dt!r} s (the FMU's internal step)",
                Fmi2Status.error,
            )
            return False
        try:
            until = stepper.t + round(steps) * stepper.dt
            out = stepper.advance(until, com=self._values["com"], fr=self._values["fr"])
        except ehsa.ScenarioError as error:
            self.log(str(error), Fmi2Status.error)
            return False
        self._publish(out)
        return True

    def terminate(self):
        # the compiled loop is let go here, before the host frees the instance: freed
        # later, pythonfmu 0.7.0's teardown corrupts the heap of a Python host
        self._stepper = None

    def _publish(self, out):
        for name, value in out.values.items():
            if name in self._values and name not in ("com", "fr"):
                self._values[name] = value
