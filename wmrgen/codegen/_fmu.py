"""``wmrgen export-fmu``: an FMI 2.0 co-simulation FMU of the sampled controller, or of
the controller with the example plant (``closed_loop``), built from the C that
``export-c`` writes.

The controller FMU takes the pose (x, y, theta) as inputs and gives v, w, d_hat,
e and the reference as outputs; the closed-loop FMU has no inputs and gives the
signals of ``wmrgen sim`` (zoh). Every runtime number of the scenario is a
tunable parameter (``time.dt`` fixed), with its unit, meaning and start value,
from the parameter specification. The communication step is the sample time.
The GUID is a digest of the FMU's sources and description, so the same
scenario gives the same FMU. The binary is compiled here, for this platform
(``binaries/linux64`` on x86-64 Linux); the sources ship in ``sources/``.
"""

from __future__ import annotations

import hashlib
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from importlib.resources import files
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from ..model import DT, T_END
from ..model._plant import INITIAL_POSE
from ..scenario import Scenario
from ._compiler import find_compiler
from ._export import ExportError, export_c, export_structure
from ._templates import render

#: Outputs of the controller FMU: name, unit, meaning, the C expression in fmu.c.
CONTROLLER_OUTPUTS = (
    ("v", "m/s", "forward velocity command, eq (11)", "o.v"),
    ("w", "rad/s", "angular velocity command, eq (11)", "o.w"),
    ("d_hat_x", "m/s", "disturbance estimate, world x, eq (8)", "o.d_hat[0]"),
    ("d_hat_y", "m/s", "disturbance estimate, world y, eq (8)", "o.d_hat[1]"),
    ("e_D", "m", "posture error along the heading", "o.e[0]"),
    ("e_L", "m", "posture error across the heading", "o.e[1]"),
    ("e_theta", "rad", "heading error", "o.e[2]"),
    ("x_d", "m", "reference x", "o.ref[0]"),
    ("y_d", "m", "reference y", "o.ref[1]"),
    ("theta_d", "rad", "reference heading", "o.ref[2]"),
    ("v_r", "m/s", "reference speed", "o.ref[3]"),
    ("w_r", "rad/s", "reference turn rate", "o.ref[4]"),
)
#: The closed loop's own signals: the plant's pose and its slip.
PLANT_OUTPUTS = {"x": ("m", "pose x", "m->pose[0]"), "y": ("m", "pose y", "m->pose[1]"),
                 "theta": ("rad", "heading", "m->pose[2]"),
                 "d_x": ("m/s", "slip disturbance, world x, eq (2)-(4)", "d[0]"),
                 "d_y": ("m/s", "slip disturbance, world y, eq (2)-(4)", "d[1]")}
INPUTS = (("x", "m", "measured pose x"), ("y", "m", "measured pose y"),
          ("theta", "rad", "measured heading"))
#: The C files of export-c that the binary is compiled from.
SOURCES = ("wmr.c", "wmr.h", "wmr_generated.c", "wmr_generated.h", "wmr_generated_unit.c")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: The translation units of the binary (SourceFiles: an importer can rebuild it elsewhere).
COMPILED = ("fmu.c", "wmr.c", "wmr_generated_unit.c")
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
#: Units the description leaves out (FMI: no unit is a dimensionless number).
DIMENSIONLESS = ("", "-")


def platform_folder() -> str:
    """The FMI 2.0 name of this platform's binaries folder."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system())
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    if system is None:
        raise ExportError(f"no FMI 2.0 binaries folder for {platform.system()}")
    return system + bits


def _outputs(a, closed_loop: bool) -> list[tuple[str, str, str, str]]:
    law = [(s.name, s.unit, s.meaning, f"o.{s.name}") for s in a.law.signals]
    if not closed_loop:
        return [*CONTROLLER_OUTPUTS, *law]
    known = {name: (unit, meaning, c) for name, unit, meaning, c in [*CONTROLLER_OUTPUTS, *law]}
    known.update(PLANT_OUTPUTS)
    return [(name, *known[name]) for name in a.signal_names if name != "t"]


def _fill(outputs, closed_loop: bool) -> str:
    lines = []
    if closed_loop:
        lines += ["        double u[2], d[2];", "        u[0] = o.v;", "        u[1] = o.w;",
                  "        wmr_disturbance_example(&m->p, m->pose, u, d);"]
    lines += [f"        m->out[{i}] = {c};" for i, (_, _, _, c) in enumerate(outputs)]
    return "\n".join(lines)


def _variable(name, vr, causality, variability, unit, description, start=None,
              initial=None) -> str:
    attributes = f'name={quoteattr(name)} valueReference="{vr}" causality="{causality}" ' \
                 f'variability="{variability}"'
    if initial:
        attributes += f' initial="{initial}"'
    real = (f' start="{start!r}"' if start is not None else "") + \
        (f" unit={quoteattr(unit)}" if unit not in DIMENSIONLESS else "")
    return (f"    <ScalarVariable {attributes} description={quoteattr(description)}>\n"
            f"      <Real{real}/>\n    </ScalarVariable>")


def model_description(scenario: Scenario, closed_loop: bool, identifier: str,
                      guid: str) -> str:
    """modelDescription.xml, from the parameter specification of the structure."""
    a = export_structure(scenario).assemble()
    entries = a.entries
    values = a.vector(scenario.__getitem__)
    variables, units = [], set()
    for vr, (entry, value) in enumerate(zip(entries, values)):
        p = entry.parameter
        variability = "fixed" if p is DT else "tunable"
        text = f"{p.meaning} [{p.unit}], {p.equation}; must be {p.rule.text}"
        variables.append(_variable(entry.name, vr, "parameter", variability, p.unit, text,
                                   float(value), "exact"))
        units.add(p.unit)
    n = len(entries)
    for i, value in enumerate(scenario.initial_pose):
        unit = "rad" if i == 2 else "m"
        if closed_loop:
            variables.append(_variable(f"{INITIAL_POSE.key}[{i}]", n + i, "parameter", "fixed",
                                       unit, f"initial pose {'xy'[i] if i < 2 else 'theta'}",
                                       float(value), "exact"))
    if not closed_loop:
        for i, (name, unit, meaning) in enumerate(INPUTS):
            variables.append(_variable(name, n + 3 + i, "input", "continuous", unit,
                                       meaning + " (read at each sample)",
                                       float(scenario.initial_pose[i])))
    outputs = _outputs(a, closed_loop)
    first_output = len(variables) + 1  # ModelStructure indices are 1-based
    for i, (name, unit, meaning, _) in enumerate(outputs):
        variables.append(_variable(name, n + 6 + i, "output", "discrete", unit,
                                   meaning + " (at the current sample)", None, "calculated"))
        units.add(unit)
    units |= {"m", "rad"}
    unit_list = "\n".join(f"    <Unit name={quoteattr(u)}/>"
                          for u in sorted(units - set(DIMENSIONLESS)))
    unknowns = "\n".join(f'      <Unknown index="{first_output + i}"/>' for i in range(len(outputs)))
    what = ("controller and example plant, closed loop" if closed_loop
            else "sampled controller and observer")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(identifier)} guid="{guid}"
  description={quoteattr(f"{scenario.name}: {what}; {escape(scenario.description)}")}
  generationTool="wmrgen" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="false"
    canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false" canGetAndSetFMUstate="false"
    canSerializeFMUstate="false" providesDirectionalDerivative="false">
    <SourceFiles>
{chr(10).join(f'      <File name="{name}"/>' for name in COMPILED)}
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{unit_list}
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="calls that failed and why"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="{scenario[T_END]!r}" stepSize="{scenario[DT]!r}"/>
  <ModelVariables>
{chr(10).join(variables)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def export_fmu(scenario: Scenario, path: Path, closed_loop: bool = False,
               compiler: str | None = None) -> Path:
    """Write the FMU of ``scenario`` to ``path`` (a ``.fmu`` file, replaced whole)."""
    path = Path(path)
    if path.suffix != ".fmu":
        raise ExportError(f"{path}: the file must end in .fmu")
    a = export_structure(scenario).assemble()
    identifier = "wmr_closed_loop" if closed_loop else "wmr_controller"
    outputs = _outputs(a, closed_loop)
    with tempfile.TemporaryDirectory(prefix="wmrgen-fmu-") as staging:
        staging = Path(staging)
        export_c(scenario, staging / "c", compiler)
        sources = staging / "fmu" / "sources"
        sources.mkdir(parents=True)
        for name in SOURCES:
            shutil.copy(staging / "c" / name, sources / name)
        for name in FMI_HEADERS:
            (sources / name).write_bytes((files(__package__) / "fmi2" / name).read_bytes())
        dt_index = [e.name for e in a.entries].index(DT.key)
        context = dict(model_identifier=identifier, scenario=scenario.name,
                       closed_loop=int(closed_loop), n_outputs=len(outputs),
                       dt_field=DT.entries()[0].c_name, dt_index=dt_index,
                       fill_outputs=_fill(outputs, closed_loop),
                       pose0_defaults="\n".join(f"    m->pose0[{i}] = {float(v)!r};"
                                                for i, v in enumerate(scenario.initial_pose)),
                       what=("The controller with the example plant: no inputs, the signals of "
                             "`wmrgen sim` out." if closed_loop else
                             "The sampled controller: the pose in, v, w, d_hat, e, the "
                             "reference out."))
        draft = render("fmu.c.in", guid="{}", **context)
        digest = hashlib.sha256(draft.encode() + model_description(
            scenario, closed_loop, identifier, "").encode())
        for name in SOURCES:
            digest.update((sources / name).read_bytes())
        guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
        (sources / "fmu.c").write_text(render("fmu.c.in", guid=guid, **context))
        (staging / "fmu" / "modelDescription.xml").write_text(
            model_description(scenario, closed_loop, identifier, guid))
        binaries = staging / "fmu" / "binaries" / platform_folder()
        binaries.mkdir(parents=True)
        library = binaries / (identifier + (".dll" if platform.system() == "Windows" else
                                            ".dylib" if platform.system() == "Darwin" else ".so"))
        command = [find_compiler(compiler), *FLAGS, "-I", str(sources), "-o", str(library),
                   *(str(sources / name) for name in COMPILED), "-lm"]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise ExportError(f"compiling the FMU failed ({' '.join(command)}):\n"
                              f"{result.stderr or result.stdout}")
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{path.name}.part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for file in sorted((staging / "fmu").rglob("*")):
                if file.is_file():  # a fixed date: the same sources give the same archive
                    entry = zipfile.ZipInfo(file.relative_to(staging / "fmu").as_posix(),
                                            date_time=ZIP_DATE)
                    entry.compress_type = zipfile.ZIP_DEFLATED
                    entry.external_attr = 0o644 << 16
                    archive.writestr(entry, file.read_bytes())
        partial.replace(path)
    return path
