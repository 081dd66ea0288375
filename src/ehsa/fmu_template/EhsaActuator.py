"""ehsa's servo-actuator as an FMI 2.0 co-simulation slave (pythonfmu), written into the
FMU by ``ehsa export-fmu``: the resolved scenario beside it in the FMU's resources, every
numeric key a parameter by its dotted name, ``com`` [m] and ``fr`` [N] in, the traces'
channels out, stepped by :class:`ehsa.Stepper` at the scenario's ``solver.dt``.

The host needs a Python environment with ehsa (and pythonfmu) installed. A refusal (a
communication step off the grid, parameters that make no valid scenario, a diverging
run) raises: pythonfmu returns it to the host as ``fmi2Fatal`` (any exception of the
slave's Python is fatal to pythonfmu 0.7; a ``False`` from ``do_step`` would be
``fmi2Discard``, which it reports as a terminated simulation, so that fmpy ends the run
quietly); its message reaches the host's logger with debug logging on.
"""

import atexit
import ctypes
import json
import math
import sys
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

import ehsa
from ehsa.scenario.tables import MAX_STEPS

SCENARIO_FILE = "scenario.toml"
INTERFACE_FILE = "interface.json"
#: The FMU binaries whose Python state is let go before a Python host exits.
_RELEASED_AT_EXIT: set = set()


def release_python_state_at_exit(binary: Path) -> None:
    """Have pythonfmu's ``finalizePythonInterpreter`` of the FMU's ``binary`` run when
    the Python interpreter finalizes (Linux).

    pythonfmu 0.7.0's library holds its interpreter state in a namespace-scope
    ``std::shared_ptr`` and resets it again in its ELF destructor. glibc keeps such a C++
    library loaded until the process exits (it has unique symbols), and ``exit()`` runs
    the C++ static destructors before the ELF destructors: the reset then decrements a
    reference count inside the freed control block (valgrind: an invalid read in
    ``finalizePythonInterpreter`` of a block freed in ``__run_exit_handlers``). Where
    that block lies in glibc's unsorted bin, the count is the low half of its back link,
    and a later free aborts with "corrupted double-linked list" (exit 134). Resetting it
    while Python finalizes, before ``exit()``'s handlers, releases the state once, while
    it is alive; the static destructor and the ELF destructor then find it empty. In a
    host that is not Python, Python finalizes within the static destructor's release (of
    the interpreter pythonfmu started): the call then empties the pointer before the ELF
    destructor resets it again. The ctypes handle keeps the library loaded until then."""
    if not sys.platform.startswith("linux") or binary in _RELEASED_AT_EXIT or not binary.is_file():
        return
    atexit.register(ctypes.CDLL(str(binary)).finalizePythonInterpreter)
    _RELEASED_AT_EXIT.add(binary)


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
        release_python_state_at_exit(folder.parent / "binaries" / "linux64" / f"{self.modelName}.so")
        self._scenario = ehsa.load_scenario(folder / SCENARIO_FILE)
        interface = json.loads((folder / INTERFACE_FILE).read_text())
        self.version = ehsa.__version__
        described = [*interface["parameters"], *interface["outputs"]]
        self._units = sorted({"m", "N"} | {v["unit"] for v in described if v["unit"]})
        self._parameters = {p["key"]: p["start"] for p in interface["parameters"]}
        self._values = dict.fromkeys(("com", "fr", *[o["name"] for o in interface["outputs"]]), 0.0)
        self._values.update(interface["initial"])
        self._stepper = None
        self._start_time, self._run_length = 0.0, None  # the host's experiment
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

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = start_time
        self._run_length = None if stop_time is None else stop_time - start_time

    def exit_initialization_mode(self):
        changed = {key: value for key, value in self._parameters.items() if value != self._start(key)}
        try:
            solver = self._host_solver(self._parameters["solver.dt"])
            self._stepper = ehsa.Stepper(self._scenario.updated({**changed, **solver}))
        except ehsa.ScenarioError as error:  # the parameters set make no valid scenario
            self._refuse(str(error))
        self._publish(self._stepper.advance(0.0, com=self._values["com"], fr=self._values["fr"]))

    def _host_solver(self, dt: float) -> dict:
        """The solver keys the FMU does not expose, from what the host sets (``dt`` [s]
        among the parameters): a trace sample every step (the host samples the outputs
        at its communication points), and the run as long as the host's experiment (to
        its stop time; without one, as long as the stepper counts steps), so that a
        delay is checked against it."""
        run_length = dt * MAX_STEPS / 2 if self._run_length is None else self._run_length
        return {"solver.output_dt": dt, "solver.duration": max(run_length, dt)}

    def _start(self, key):
        table, name = key.split(".")
        return getattr(getattr(self._scenario, table), name)

    def do_step(self, current_time, step_size):
        stepper = self._stepper
        stands_at = self._start_time + stepper.t
        if not math.isclose(current_time, stands_at, rel_tol=1e-12, abs_tol=1e-3 * stepper.dt):
            self._refuse(
                f"communication point {current_time!r} s: the FMU stands at {stands_at!r} s "
                "(it steps forward from where it stands)"
            )
        steps = step_size / stepper.dt
        if not math.isclose(steps, round(steps), rel_tol=1e-9) or round(steps) < 1:
            self._refuse(
                f"communication step {step_size!r} s: must be a whole multiple of solver.dt = "
                f"{stepper.dt!r} s (the FMU's internal step)"
            )
        until = stepper.t + round(steps) * stepper.dt
        try:
            out = stepper.advance(until, com=self._values["com"], fr=self._values["fr"])
        except ehsa.ScenarioError as error:  # a diverging run, or one past the steps it counts
            self._refuse(str(error))
        self._publish(out)
        return True

    def _refuse(self, message: str):
        """Refuse the host's call: ``message`` logged as an error (the host hears it with
        debug logging on) and raised (pythonfmu returns ``fmi2Fatal``, which fmpy raises)."""
        self.log(message, Fmi2Status.error)
        raise ehsa.ScenarioError(message)

    def _publish(self, out):
        for name, value in out.values.items():
            if name in self._values and name not in ("com", "fr"):
                self._values[name] = value
