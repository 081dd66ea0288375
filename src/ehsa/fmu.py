"""``ehsa export-fmu``: a scenario as an FMI 2.0 co-simulation FMU (pythonfmu).

The FMU holds the slave ``fmu_template/EhsaActuator.py``, the resolved scenario and its
interface (every numeric key a parameter by its dotted name, with its unit, description
and start value; the inputs ``com`` [m] and ``fr`` [N]; the outputs); its model
description carries the unit definitions and the ehsa version. It runs where Python
with ehsa and pythonfmu is installed (pythonfmu's FMUs embed the host's Python).
"""

import json
import shutil
import tempfile
from pathlib import Path

from ._io import write_atomically
from .errors import ScenarioError
from .result import TRACES
from .scenario import Scenario
from .scenario.describe import key_infos
from .scenario.tables import STEPPED_METHODS
from .simulation import servo_channels
from .stepper import Stepper

#: The outputs, in order (the chamber pressures with a compressible fluid).
OUTPUTS = ("xj", "dxj", "xs", "p12", "qj", "cor", "ff", "fatt", "p1", "p2")
#: Tables whose keys are not parameters: the signals (the inputs replace them) and the
#: run's length and sampling (the host's).
NOT_PARAMETERS = ("command.", "load.", "solver.duration", "solver.output_dt")
TEMPLATE = Path(__file__).with_name("fmu_template") / "EhsaActuator.py"


def _fmi_unit(unit: str) -> str:
    """A unit as the FMU names it: the keys' spelling (``m³/s``), ``1`` for a ratio."""
    return "1" if unit == "-" else unit.replace("^3", "³").replace("^2", "²")


def interface(scenario: Scenario) -> dict:
    """The FMU's variables: parameters (dotted key, start, unit, description), the
    outputs, and the values at t = 0 of the inputs (the scenario's signals: their start
    values) and the outputs."""
    infos = {info.key: info for info in key_infos("ehsa")}
    tables = scenario.to_dict().items()
    values = {f"{t}.{k}": v for t, table in tables if isinstance(table, dict) for k, v in table.items()}
    parameters = [
        {
            "key": key,
            "start": value,
            "unit": _fmi_unit(infos[key].unit) if key in infos else "",
            "description": infos[key].description if key in infos else "",
        }
        for key, value in values.items()
        if isinstance(value, (int, float))
        and not isinstance(value, bool)
        and not key.startswith(NOT_PARAMETERS)
    ]
    channels = [name for name in OUTPUTS if name in servo_channels(scenario)]
    outputs = [{"name": n, "unit": _fmi_unit(TRACES[n][0]), "description": TRACES[n][1]} for n in channels]
    initial = Stepper(scenario).advance(0.0).values
    # the inputs' start values are the signals' (the fr channel adds the load KA·XJ)
    inputs = {"com": scenario.command.value(0.0), "fr": scenario.load.value(0.0)}
    at_start = {**inputs, **{name: initial[name] for name in channels}}
    return {"parameters": parameters, "outputs": outputs, "initial": at_start}


def export_fmu(scenario: Scenario, out: Path) -> Path:
    """Write ``scenario`` as the co-simulation FMU ``out`` (whole or not at all)."""
    try:
        from pythonfmu.builder import FmuBuilder
    except ImportError:
        raise ScenarioError("export-fmu needs pythonfmu: pip install 'ehsa[fmu]'") from None
    if not scenario.servo:
        raise ScenarioError(f"kind = {scenario.kind!r}: an FMU holds the servomechanism ('ehsa')", "kind")
    if not scenario.solver.chosen.stepped:
        raise ScenarioError(
            f"solver.method = {scenario.solver.method!r}: an FMU steps the fixed-step methods "
            f"({', '.join(map(repr, STEPPED_METHODS))})",
            "solver.method",
        )
    out = Path(out)
    if out.suffix != ".fmu":
        raise ScenarioError(f"out = {str(out)!r}: must name a .fmu file", "out")
    with tempfile.TemporaryDirectory(prefix="ehsa-fmu-") as folder:
        build = Path(folder)
        script = build / TEMPLATE.name
        shutil.copy(TEMPLATE, script)
        (build / "scenario.toml").write_text(scenario.to_toml())
        (build / "interface.json").write_text(json.dumps(interface(scenario)))
        resources = [build / "scenario.toml", build / "interface.json"]
        FmuBuilder.build_FMU(script, dest=build / "dist", project_files=resources)
        built = build / "dist" / "EhsaActuator.fmu"
        write_atomically(out, lambda tmp: shutil.copyfile(built, tmp))
    return out
