"""``wmrgen export-fmu``: an FMI 2.0 co-simulation FMU of the sampled controller, or of
the controller with the example plant (``closed_loop``), built from the C that
``export-c`` writes.

The controller FMU takes the pose (x, y, theta) as inputs and gives the members
of ``wmr_output`` (v, w, d_hat, e, the law's own signals, the reference) as
outputs; the closed-loop FMU has no inputs and gives the signals of ``wmrgen
sim`` (zoh). Every runtime number of the scenario is a tunable parameter
(``time.dt`` fixed), with its unit, meaning and start value, from the
parameter specification; every input and output has the unit and meaning of
its signal declaration. ``fmu.c`` and ``modelDescription.xml`` are rendered
from ``templates/``, from the same export plan as the C folder. The
communication step is the sample time. The GUID is a digest of the FMU's
sources and description, so the same scenario gives the same FMU. The binary
is compiled here, for this platform (``binaries/linux64`` on x86-64 Linux);
the sources ship in ``sources/``. fmu.c checks every call against the FMI 2.0
co-simulation calling sequence (one table of the states each call is allowed in)
and its arguments, value references against the table :func:`variable_table`
renders from the description's variables; a refused call returns fmi2Error, logs
why and changes nothing.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import tempfile
import uuid
import zipfile
from importlib.resources import files
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from .._io import atomic_writer
from ..errors import ExportError
from ..model import DT, T_END
from ..model._plant import INITIAL_POSE
from ..model.plants._wheels import V_ACHIEVED, W_ACHIEVED
from ..scenario import Scenario
from ..spec import Signal, elements
from ..spec._units import UnitError, element_unit, exponents
from ._compiler import compile_c, find_compiler
from ._fmi_check import check_model_description
from ._export import context, write_export
from ._plan import GENERATED, REFERENCE_INPUTS, Export, export_plan
from ._templates import c_double, render

#: The C files of export-c that the binary is compiled from.
SOURCES = ("wmr.c", "wmr.h", f"{GENERATED}.c", f"{GENERATED}.h", f"{GENERATED}_unit.c")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: The translation unit of the binary (SourceFiles: an importer can rebuild it elsewhere);
#: fmu.c includes wmr.c and the generated C, whose functions it makes static.
COMPILED = ("fmu.c",)
#: Hidden visibility, and everything but the fmi2* functions static (fmu.c is one unit):
#: the binary exports the fmi2* functions only, so two wmrgen FMUs in one process never
#: run each other's code.
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
#: Units the description leaves out (FMI: no unit is a dimensionless number).
DIMENSIONLESS = ("", "-")
#: Relative slack on the importer's communication points: fmi2DoStep refuses a step
#: whose start |t - k dt| or size |h - dt| is off by more than this (times max(t, 1) s,
#: dt), so rounding of t = k dt passes and a skipped or repeated step does not.
STEP_SLACK = 1e-9


def platform_folder() -> str:
    """The FMI 2.0 name of this platform's binaries folder."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system())
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    if system is None:
        raise ExportError(f"no FMI 2.0 binaries folder for {platform.system()}")
    return system + bits


#: What an FMU holds: the controller, the controller with the example plant, or the
#: example plant alone; the model identifier of each.
KINDS = {"controller": "wmr_controller", "loop": "wmr_closed_loop", "plant": "wmr_plant"}


def value_references(plan: Export, kind: str = "controller") -> dict[str, int]:
    """The first value reference of each kind of variable (fmu.c's VR_* and the
    description's valueReference): the fields of wmr_params from 0, then the initial
    pose (parameters of the closed loop and the plant), then the inputs (the
    controller's pose, encoders and planner; the plant's command), then the outputs."""
    n, n_pose = len(plan.entries), len(elements(plan.signals, "pose"))
    first = n + n_pose
    if kind == "plant":
        return {"vr_pose0": n, "vr_input": first,
                "vr_output": first + len(elements(plan.signals, "u"))}
    return {"vr_pose0": n, "vr_input": first,
            "vr_output": first + n_pose + len(encoder_inputs(plan)) + len(planner_inputs(plan))}


def planner_start(plan: Export) -> list[float]:
    """The planner inputs' start values: the scenario's path at t = 0."""
    sample = plan.function("wmr_path_sample")
    return [float(v) for v in sample(0.0, np.array(plan.defaults)).full().ravel()]


def planner_inputs(plan: Export) -> tuple:
    """The inputs after the pose and the encoders where the reference is external:
    (name, unit, what) per element of ``ref``."""
    return REFERENCE_INPUTS if plan.reference == "external" else ()


def encoder_inputs(plan: Export) -> tuple[Signal, ...]:
    """The inputs after the pose where the observer reads the achieved velocity
    (observer.input = "achieved"): the mean v, w the wheel encoders measured over the
    last sample."""
    if plan.assembly.structure.observer_input != "achieved":
        return ()
    return (V_ACHIEVED, W_ACHIEVED)


def outputs(plan: Export, kind: str) -> tuple[Signal, ...]:
    """The output signals: the members of wmr_output (controller), the signals of
    ``wmrgen sim`` but time (closed loop), or the plant's: point C's pose, the slip and
    its own signals (plant)."""
    if kind == "plant":
        return tuple(s for s in plan.signals if s.source in ("pose", "d", "plant"))
    return tuple(s for s in plan.signals if s.source != "t") if kind == "loop" else plan.outputs


def plant_parameters(plan: Export) -> set[int]:
    """The fields of wmr_params the plant's functions read (and time.dt): the plant
    FMU's parameters."""
    import casadi as ca
    used = {[e.name for e in plan.entries].index(DT.key)}
    q = ca.SX.sym("q", len(plan.entries))
    for name in ("wmr_plant_init", "wmr_plant_step", "wmr_disturbance", "wmr_plant_signals"):
        f = plan.function(name)
        arguments = [ca.SX.sym(f"a{i}", f.size_in(i)) for i in range(f.n_in() - 1)]
        values = f(*arguments, q)
        values = values if isinstance(values, (list, tuple)) else [values]
        for out in values:
            used |= {i for i in range(len(plan.entries)) if ca.depends_on(out, q[i])}
    return used


def _attribute(text) -> str:
    """Text inside a double-quoted XML attribute."""
    return escape(str(text), {'"': "&quot;"})


def _limits(rule) -> str:
    """The ``min``/``max`` attributes of a parameter's rule (those it has)."""
    return "".join(f' {name}="{value!r}"' for name, value in (("min", rule.low),
                                                               ("max", rule.high))
                   if value is not None)


def base_unit(unit: str) -> str:
    """The <BaseUnit> element of ``unit``: its SI exponents, factor 1."""
    try:
        found = exponents(unit)
    except UnitError as exc:
        raise ExportError(f"export-fmu: {exc}") from None
    return "<BaseUnit" + "".join(f' {base}="{power}"' for base, power in found.items()) + "/>"


def _unit(unit: str) -> str:
    """The ``unit`` attribute of a <Real> element, or nothing for a dimensionless
    number (an optional attribute inside a repeated block: the templates have no
    conditionals)."""
    return "" if unit in DIMENSIONLESS else f' unit="{_attribute(unit)}"'


def _pose_meaning(plan: Export, signal: Signal) -> str:
    """What the controller's pose input ``signal`` (x, y or theta) is, by plan.pose."""
    if plan.pose == "axle" and signal.index in (0, 1):
        return f"position of the axle midpoint, {signal.name}"
    return signal.meaning


def _element_unit(entry) -> str:
    """The unit of one scalar of the parameter vector (a list's element its own)."""
    return element_unit(entry.parameter.unit, entry.index)


def variables(plan: Export, kind: str) -> dict[str, list[dict]]:
    """The variables of an FMU of ``kind`` by causality (``"parameter"``, ``"input"``,
    ``"output"``), from the parameter and signal declarations of the plan: each a dict
    of its name, value reference, variability (parameters), description, start
    (parameters and inputs), unit name and limits (parameters), the text unescaped.
    modelDescription.xml and fmu.c's table of value references are rendered from it."""
    scenario, entries = plan.scenario, plan.entries
    pose = elements(plan.signals, "pose")
    refs = value_references(plan, kind)
    shown = plant_parameters(plan) if kind == "plant" else set(range(len(entries)))
    parameters = [{"name": e.name, "vr": vr,
                   "variability": "fixed" if e.parameter is DT else "tunable",
                   "description": f"{e.parameter.meaning} [{e.parameter.unit}], "
                                  f"{e.parameter.equation}; must be {e.parameter.rule.text}",
                   "start": repr(value), "unit_name": _element_unit(e),
                   "limits": _limits(e.parameter.rule)}
                  for vr, (e, value) in enumerate(zip(entries, plan.defaults)) if vr in shown]
    if kind in ("loop", "plant"):
        parameters += [{"name": f"{INITIAL_POSE.key}[{s.index}]", "vr": refs["vr_pose0"] + s.index,
                        "variability": "fixed", "description": f"initial {s.meaning}",
                        "start": repr(float(scenario.initial_pose[s.index])), "unit_name": s.unit,
                        "limits": ""} for s in pose]
    inputs = [] if kind != "controller" else [
        {"name": s.name, "vr": refs["vr_input"] + s.index, "unit_name": s.unit,
         "description": f"measured {_pose_meaning(plan, s)} (read at each sample)",
         "start": repr(float(scenario.initial_pose[s.index]))} for s in pose]
    if kind == "plant":
        inputs = [{"name": s.name, "vr": refs["vr_input"] + s.index, "unit_name": s.unit,
                   "start": "0.0", "description": f"commanded {s.meaning} (held over each step)"}
                  for s in elements(plan.signals, "u")]
    if kind == "controller":
        inputs += [{"name": s.name, "vr": refs["vr_input"] + len(pose) + i, "unit_name": s.unit,
                    "start": "0.0",
                    "description": f"mean {s.meaning.split(' (')[0]} over the last sample, as "
                                   "the wheel encoders measure it (read at each sample; the "
                                   "observer's input)"}
                   for i, s in enumerate(encoder_inputs(plan))]
        first_planner = refs["vr_input"] + len(pose) + len(encoder_inputs(plan))
        starts = planner_start(plan)
        inputs += [{"name": name, "vr": first_planner + i, "unit_name": unit,
                    "start": repr(starts[i]),
                    "description": f"the planner's reference: {what} (read at each sample)"}
                   for i, (name, unit, what) in enumerate(planner_inputs(plan))]
    described = [{"name": s.name, "vr": refs["vr_output"] + i, "unit_name": s.unit,
                  "description": f"{s.meaning} (at the current sample)"}
                 for i, s in enumerate(outputs(plan, kind))]
    return {"parameter": parameters, "input": inputs, "output": described}


def _escaped(variable: dict) -> dict:
    """A variable of :func:`variables` as the description's template takes it."""
    return {**variable, "name": _attribute(variable["name"]),
            "description": _attribute(variable["description"]),
            "unit": _unit(variable["unit_name"])}


def model_description(plan: Export, kind: str, identifier: str, guid: str) -> str:
    """modelDescription.xml of an FMU of ``kind`` (:data:`KINDS`), from
    :func:`variables`."""
    scenario = plan.scenario
    found = {causality: [_escaped(v) for v in listed]
             for causality, listed in variables(plan, kind).items()}
    parameters, inputs = found["parameter"], found["input"]
    first = len(parameters) + len(inputs) + 1  # ModelStructure indices are 1-based
    described = [{**v, "index": first + i} for i, v in enumerate(found["output"])]
    units = sorted({v["unit_name"] for v in (*parameters, *inputs, *described)}
                   - set(DIMENSIONLESS))
    what = {"loop": "controller and example plant, closed loop",
            "plant": f"the example plant ({plan.assembly.plant.name}) alone",
            "controller": "sampled controller and observer"}[kind]
    return render("modelDescription.xml.in", identifier=identifier, guid=guid,
                  description=_attribute(f"{scenario.name}: {what}; {scenario.description}"),
                  sources=[{"name": name} for name in COMPILED],
                  units=[{"name": _attribute(u), "base": base_unit(u)} for u in units],
                  stop_time=repr(scenario[T_END]), step_size=repr(scenario[DT]),
                  parameters=parameters, inputs=inputs, outputs=described)


#: fmu.c's name of each kind of variable (a parameter by its variability).
C_KINDS = {("parameter", "fixed"): "FIXED_PARAMETER",
           ("parameter", "tunable"): "TUNABLE_PARAMETER",
           ("input", None): "INPUT", ("output", None): "OUTPUT"}


def variable_table(plan: Export, kind: str) -> list[dict]:
    """fmu.c's table of the value references from 0 to the last output's: the kind of
    the variable of each (``UNDECLARED`` where the description has none, so the FMU
    refuses it) and its name (a field of wmr_params keeps its name where the plant FMU
    does not declare it: a message about the field names it)."""
    found = variables(plan, kind)
    table = [{"kind": "UNDECLARED", "name": "(none)"}
             for _ in range(value_references(plan, kind)["vr_output"] + len(found["output"]))]
    for vr, entry in enumerate(plan.entries):
        table[vr]["name"] = entry.name
    for causality, listed in found.items():
        for v in listed:
            table[v["vr"]] = {"kind": C_KINDS[causality, v.get("variability")], "name": v["name"]}
    return table


def _fmu_c(plan: Export, kind: str, identifier: str, guid: str) -> str:
    signals = outputs(plan, kind)
    return render("fmu.c.in", **context(plan), **value_references(plan, kind), guid=guid,
                  model_identifier=identifier, closed_loop=int(kind == "loop"),
                  plant_only=int(kind == "plant"),
                  achieved=int(bool(encoder_inputs(plan))),
                  external_flag=int(plan.reference == "external"),
                  planner0=[{"index": i, "value": c_double(v)} for i, v in
                            enumerate(planner_start(plan))] if plan.reference == "external"
                  else [],
                  n_outputs=len(signals), step_slack=c_double(STEP_SLACK),
                  variables=variable_table(plan, kind),
                  outputs=[{"index": i, "expression": plan.c_value(s, "o", "m->pose")}
                           for i, s in enumerate(signals)],
                  pose0=[{"index": i, "value": repr(float(v))}
                         for i, v in enumerate(plan.scenario.initial_pose)],
                  what={"loop": "The controller with the example plant: no inputs, the signals "
                                "of `wmrgen sim` out.",
                        "plant": "The example plant alone: the command (v, w) in, its pose, "
                                 "slip and signals out.",
                        "controller": "The sampled controller: the pose in, the members of "
                                      "wmr_output out."}[kind])


def export_fmu(scenario: Scenario, path: Path, closed_loop: bool = False,
               compiler: str | None = None, pose: str = "c", reference: str = "path",
               plant: bool = False) -> Path:
    """Write the FMU of ``scenario`` to ``path`` (a ``.fmu`` file, replaced whole): the
    controller, with ``closed_loop`` the controller and the example plant, with
    ``plant`` the example plant alone (to connect to the controller FMU in any tool).
    The controller reads the pose of ``pose``, ``"c"`` or ``"axle"``
    (:data:`~._plan.POSES`), and its reference from ``reference``."""
    path = Path(path)
    if path.suffix != ".fmu":
        raise ExportError(f"{path}: the file must end in .fmu")
    if closed_loop and plant:
        raise ExportError("export-fmu: --closed-loop and --plant are two different FMUs; "
                          "choose one")
    plan = export_plan(scenario, pose, reference)
    kind = "plant" if plant else "loop" if closed_loop else "controller"
    identifier = KINDS[kind]
    with tempfile.TemporaryDirectory(prefix="wmrgen-fmu-") as staging:
        staging = Path(staging)
        write_export(plan, staging / "c", compiler, measured=False)
        sources = staging / "fmu" / "sources"
        sources.mkdir(parents=True)
        for name in SOURCES:
            shutil.copy(staging / "c" / name, sources / name)
        for name in FMI_HEADERS:
            (sources / name).write_bytes((files(__package__) / "fmi2" / name).read_bytes())
        digest = hashlib.sha256(_fmu_c(plan, kind, identifier, "{}").encode()
                                + model_description(plan, kind, identifier, "").encode())
        for name in SOURCES:
            digest.update((sources / name).read_bytes())
        guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
        (sources / "fmu.c").write_text(_fmu_c(plan, kind, identifier, guid))
        description = model_description(plan, kind, identifier, guid)
        problems = check_model_description(description)
        if problems:  # a fault of this exporter, never of the scenario
            raise ExportError(f"export-fmu: modelDescription.xml breaks FMI 2.0: {problems[0]}"
                              + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
        (staging / "fmu" / "modelDescription.xml").write_text(description)
        binaries = staging / "fmu" / "binaries" / platform_folder()
        binaries.mkdir(parents=True)
        library = binaries / (identifier + (".dll" if platform.system() == "Windows" else
                                            ".dylib" if platform.system() == "Darwin" else ".so"))
        compile_c(find_compiler(compiler), [*FLAGS, "-I", str(sources)],
                  [sources / name for name in COMPILED], library, what="compiling the FMU",
                  error=ExportError)
        # under a name of its own beside path, renamed over it when whole: a full disk
        # or a kill leaves the earlier file as it was
        with atomic_writer(path, "wb") as handle, \
                zipfile.ZipFile(handle, "w", zipfile.ZIP_DEFLATED) as archive:
            for file in sorted((staging / "fmu").rglob("*")):
                if file.is_file():  # a fixed date: the same sources give the same archive
                    entry = zipfile.ZipInfo(file.relative_to(staging / "fmu").as_posix(),
                                            date_time=ZIP_DATE)
                    entry.compress_type = zipfile.ZIP_DEFLATED
                    entry.external_attr = 0o644 << 16
                    archive.writestr(entry, file.read_bytes())
    return path
