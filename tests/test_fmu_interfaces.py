"""The FMUs and the exported C where other tools meet them: every unit with its
BaseUnit, outputs in Initialization Mode, only the FMI functions exported (two
FMUs in one process), parameter ranges as min/max, messages naming the FMU
variable."""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import wmrgen
from wmrgen.codegen._export import export_c
from wmrgen.codegen._fmu import export_fmu
from wmrgen.codegen._plan import export_plan

pytest.importorskip("fmpy")
import fmpy  # noqa: E402
import reference_model as rm  # noqa: E402
from test_fmu import PLANT_ATOL, _Controller, _zoh  # noqa: E402
from tiers import exhaustive, slow  # noqa: E402

#: SI exponents of every unit the built-in specification uses, written out by hand
#: (N = kg m s^-2; FMI 2.0 counts rad as a base unit): the test's own derivation.
EXPONENTS = {"m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1},
             "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
             "rad/s^2": {"rad": 1, "s": -2}, "1/s": {"s": -1}, "1/m": {"m": -1},
             "1/m^2": {"m": -2}, "N m": {"kg": 1, "m": 2, "s": -2},
             "N m s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
             "kg m^2": {"kg": 1, "m": 2}, "m s": {"m": 1, "s": 1}}
#: The outputs after fmi2ExitInitializationMode against those read in Initialization
#: Mode: the same computation on the same state, so equal to the last bit.
INIT_ATOL = 0.0


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Controller and closed-loop FMUs of the paper's circle and of the dynamic plant."""
    root = tmp_path_factory.mktemp("fmus")
    cases = {"paper": _zoh("circle_proposed"),
             "dynamic": _zoh("circle_conventional").with_values({"plant.kind": "dynamic"})}
    return {(name, kind): export_fmu(s, root / f"{name}-{kind}.fmu", closed_loop=kind == "loop")
            for name, s in cases.items() for kind in ("controller", "loop")}


def _description(fmu) -> ET.Element:
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def test_every_unit_has_the_base_unit_of_its_name(fmus):
    for fmu in fmus.values():
        root = _description(fmu)
        declared = {}
        for unit in root.iter("Unit"):
            base = unit.find("BaseUnit")
            assert base is not None, (fmu.name, unit.get("name"))
            assert set(base.attrib) <= {"kg", "m", "s", "A", "K", "mol", "cd", "rad"}
            declared[unit.get("name")] = {k: int(v) for k, v in base.attrib.items()}
        assert declared == {name: EXPONENTS[name] for name in declared}, fmu.name
        used = {real.get("unit") for real in root.iter("Real")} - {None}
        assert used == set(declared), fmu.name


@pytest.mark.parametrize("case", ["paper", "dynamic"])
def test_outputs_read_in_initialization_mode_are_those_after_it(fmus, case, tmp_path):
    scenario = _zoh("circle_proposed")
    controller = _Controller(fmus[(case, "controller")], tmp_path)
    names = [v.name for v in controller.description.modelVariables if v.causality == "output"]
    controller.fmu.setupExperiment(startTime=0.0)
    controller.fmu.enterInitializationMode()
    controller.set_pose(scenario.initial_pose)
    during = controller.get(*names)
    controller.fmu.exitInitializationMode()
    after = controller.get(*names)
    controller.close()
    np.testing.assert_allclose(during, after, rtol=0, atol=INIT_ATOL)
    if case == "paper":  # the paper's first command, the estimate 0 (reading R2)
        assert after[names.index("w")] == pytest.approx(25.8, abs=0.05)
        assert after[names.index("d_hat_y")] == 0.0


def _exported_symbols(library) -> set[str]:
    listing = subprocess.run(["nm", "-D", "--defined-only", str(library)], check=True,
                             capture_output=True, text=True).stdout
    return {line.split()[-1] for line in listing.splitlines() if line.strip()}


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not on PATH")
def test_the_fmu_binary_exports_only_the_fmi_functions(fmus, tmp_path):
    for fmu in fmus.values():
        fmpy.extract(str(fmu), unzipdir=str(tmp_path / fmu.stem))
        (library,) = (tmp_path / fmu.stem / "binaries").rglob("*.so")
        exported = _exported_symbols(library)
        assert "fmi2DoStep" in exported and all(name.startswith("fmi2") for name in exported), \
            sorted(n for n in exported if not n.startswith("fmi2"))


@slow  # builds and runs two FMUs; the export symbols' test above runs in every tier
def test_a_second_fmu_loaded_after_a_global_first_runs_its_own_code(tmp_path):
    """The first FMU's symbols made global (RTLD_GLOBAL) cannot stand in for the
    second's: each calls its own wmr_* code."""
    first, second = _zoh("circle_proposed", 4.0), _zoh("circle_proposed", 4.0).with_values(
        {"observer.L": 5.0, "gains.kD": 1.5})
    one = export_fmu(first, tmp_path / "one.fmu", closed_loop=True)
    two = export_fmu(second, tmp_path / "two.fmu", closed_loop=True)
    fmpy.extract(str(one), unzipdir=str(tmp_path / "one"))
    (library,) = (tmp_path / "one" / "binaries").rglob("*.so")
    ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    got = fmpy.simulate_fmu(str(two), stop_time=4.0, output_interval=second.dt)
    run = wmrgen.simulate(second)
    assert np.max(np.abs(got["v"] - run.v)) <= 1e-12


def _api_names(header: str) -> set[str]:
    return set(re.findall(r"^WMR_API [^(]*?\b(wmr_\w+)\(", header, flags=re.M))


@slow  # builds a shared library of the export
@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not on PATH")
def test_a_shared_library_of_the_export_exports_only_the_documented_api(tmp_path):
    export_c(_zoh("circle_proposed"), tmp_path / "c")
    folder = tmp_path / "c"
    library = folder / "libwmr.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-o",
                    str(library), str(folder / "wmr.c"), str(folder / "wmr_generated_unit.c"),
                    "-lm"], check=True, capture_output=True)
    documented = _api_names((folder / "wmr.h").read_text())
    assert {"wmr_step", "wmr_step_achieved", "wmr_init", "wmr_params_check"} <= documented
    assert _exported_symbols(library) == documented
    cmake = (folder / "CMakeLists.txt").read_text()
    assert "C_VISIBILITY_PRESET hidden" in cmake


def test_parameters_carry_their_ranges_as_min_and_max(fmus):
    plan = export_plan(_zoh("circle_proposed"))
    variables = {v.name: v for v in fmpy.read_model_description(
        str(fmus[("paper", "controller")])).modelVariables}
    for entry in plan.entries:
        rule = entry.parameter.rule
        variable = variables[entry.name]
        for bound, attribute in ((rule.low, "min"), (rule.high, "max")):
            got = getattr(variable, attribute)
            assert (None if got is None else float(got)) == bound, (entry.name, attribute)
    assert float(variables["gains.kD"].min) == 0.0 and variables["gains.kD"].max is None


def test_fmpy_with_its_defaults_runs_the_closed_loop_in_whole_samples(fmus):
    """fmpy's default output step is a multiple of dt: each communication step runs
    that many samples, and the outputs at its points are the simulator's there."""
    scenario = _zoh("circle_proposed")
    got = fmpy.simulate_fmu(str(fmus[("paper", "loop")]), stop_time=scenario["time.t_end"])
    run = wmrgen.simulate(scenario)
    rows = np.rint(got["time"] / scenario.dt).astype(int)
    assert len(rows) > 2 and rows[1] > 1  # a coarser step than dt
    for name in ("x", "y", "v", "w", "d_hat_x"):
        assert np.max(np.abs(got[name] - getattr(run, name)[rows])) <= 1e-12, name


def test_a_step_that_is_not_whole_samples_is_refused_and_changes_nothing(fmus, tmp_path):
    scenario = _zoh("circle_proposed")
    controller = _Controller(fmus[("paper", "controller")], tmp_path)
    controller.start(scenario.initial_pose)
    before = controller.get("v", "w")
    with pytest.raises(fmpy.fmi1.FMICallException):
        controller.fmu.doStep(currentCommunicationPoint=0.0,
                              communicationStepSize=2.5 * scenario.dt)
    assert any("not a whole number of samples" in m for m in controller.log), controller.log
    assert controller.get("v", "w") == before
    controller.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=3 * scenario.dt)
    controller.close()


def test_the_unit_parser_knows_each_symbol_and_refuses_others():
    from wmrgen.errors import UnitError
    from wmrgen.spec._units import element_unit, exponents
    for name, expected in EXPONENTS.items():
        assert exponents(name) == expected, name
    assert exponents("-") == {} and exponents("samples") == {}
    assert element_unit("m, m, rad", 2) == "rad" and element_unit("1/s", 1) == "1/s"
    for bad in ("furlong", "m/s/s", "m^x"):
        with pytest.raises(UnitError, match=bad.replace("^", r"\^")):
            exponents(bad)


#: The axle export against the simulator: the example (and the FMU) moves point C's
#: pose to the axle midpoint and the controller moves it back, one rounding of
#: r cos(theta) and r sin(theta) each way per sample (~1e-15 m at x = 15 m), which the
#: closed loop carries over 4000 samples: 4e-13 measured on the paper's circle.
AXLE_ATOL = 1e-11


def _example_difference(scenario, folder, **options) -> float:
    """Largest |example's trajectory.csv - wmrgen sim| of ``scenario`` exported to
    ``folder`` with ``options`` (export_c's pose and reference)."""
    export_c(scenario, folder, **options)
    subprocess.run(["make", "-C", str(folder), "run"], check=True, capture_output=True)
    exported = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    return float(np.max(np.abs(exported - wmrgen.simulate(scenario).signals)))


@slow  # an export and its build of its own
def test_the_axle_pose_export_converts_with_r_and_runs_the_simulators_loop(tmp_path):
    assert _example_difference(_zoh("circle_proposed"), tmp_path / "c", pose="axle") <= AXLE_ATOL
    header = (tmp_path / "c" / "wmr.h").read_text()
    assert "the pose of the axle midpoint" in header
    assert "the pose of the axle midpoint" in (tmp_path / "c" / "README.md").read_text()


def _loop_with_the_numpy_plant(controller, scenario, reading=lambda pose: pose, before=None):
    """The controller FMU in a loop with reference_model's plant (point C's pose, read by
    the controller as ``reading(pose)``; ``before(k)`` sets more inputs at sample k):
    (v, w) per sample."""
    model = rm.model_from_scenario(scenario)
    pose = np.array(scenario.initial_pose, dtype=float)
    controller.start(reading(pose))
    rows = []
    for k in range(scenario.n_steps + 1):
        controller.set_pose(reading(pose))
        if before is not None:
            before(k)
        v, w = controller.get("v", "w")
        rows.append((v, w))
        controller.fmu.doStep(currentCommunicationPoint=k * scenario.dt,
                              communicationStepSize=scenario.dt)
        u = np.array([v, w])
        pose = rm.rk4_step(lambda t, s: rm.plant_rate(s, u, model), 0.0, pose, scenario.dt)
    controller.close()
    return np.array(rows)


@slow  # the axle export's C test runs in every tier
def test_the_axle_pose_fmu_reads_the_axle_midpoint(tmp_path):
    """The controller FMU in a loop with reference_model's plant (as test_fmu's), fed the
    axle midpoint robot.r behind point C; and the closed-loop FMU."""
    scenario = _zoh("circle_proposed", 5.0)
    fmu = export_fmu(scenario, tmp_path / "axle.fmu", pose="axle")
    variables = {v.name: v for v in fmpy.read_model_description(str(fmu)).modelVariables}
    assert "axle midpoint" in variables["x"].description
    r = scenario["robot.r"]
    axle_of = lambda c: (c[0] - r * math.cos(c[2]), c[1] - r * math.sin(c[2]), c[2])
    rows = _loop_with_the_numpy_plant(_Controller(fmu, tmp_path), scenario, axle_of)
    run = wmrgen.simulate(scenario)
    np.testing.assert_allclose(rows, np.column_stack([run.v, run.w]), rtol=0, atol=PLANT_ATOL)
    loop = export_fmu(scenario, tmp_path / "axle-loop.fmu", closed_loop=True, pose="axle")
    got = fmpy.simulate_fmu(str(loop), stop_time=5.0, output_interval=scenario.dt)
    assert np.max(np.abs(got["v"] - run.v)) <= AXLE_ATOL


def test_an_unknown_pose_is_refused_by_its_option(tmp_path):
    from wmrgen.errors import ExportError
    with pytest.raises(ExportError, match=r"--pose: 'wheel' is not one of c, axle"):
        export_c(_zoh("circle_proposed"), tmp_path / "c", pose="wheel")
    assert not (tmp_path / "c").exists()


@pytest.fixture(scope="module")
def description_text(fmus):
    with zipfile.ZipFile(fmus[("paper", "controller")]) as archive:
        return archive.read("modelDescription.xml").decode()


#: One change to the paper's controller description per rule of the checker, and the
#: problem the checker must name for it.
BROKEN = {
    "duplicate value reference": (r'(name="gains.kL" valueReference=")\d+', r"\g<1>0",
                                  "value reference 0 of Real is taken"),
    "input with initial": (r'(name="x" valueReference="\d+" causality="input")',
                           r'\g<1> initial="exact"', "initial 'exact' is not allowed"),
    "parameter variability": (r'(name="gains.kD" valueReference="\d+" causality="parameter" '
                              r'variability=")tunable', r"\g<1>continuous",
                              "is not a combination of FMI 2.0"),
    "start below min": (r'(name="gains.kD".*?\n\s*<Real start=")[^"]*', r"\g<1>-1.0",
                        "start -1.0 is below min 0.0"),
    "output missing from the structure": (r'\s*<Unknown index="\d+"/>\n(\s*</Outputs>)',
                                          r"\n\g<1>", "ModelStructure/Outputs:"),
    "unit without BaseUnit": (r'(<Unit name="m/s">)<BaseUnit[^>]*/>', r"\g<1>",
                              "unit 'm/s': no BaseUnit"),
    "wrong BaseUnit": (r'(<Unit name="m/s"><BaseUnit m="1") s="-1"', r"\g<1>",
                       "unit 'm/s': BaseUnit {'m': 1}"),
    "undeclared unit": (r'(<Unit name="rad">)<BaseUnit rad="1"/></Unit>', "",
                        "unit 'rad' is used but not declared"),
}


def test_every_fmu_this_suite_makes_passes_the_checker(fmus):
    from wmrgen.codegen._fmi_check import check_model_description
    for fmu in fmus.values():
        with zipfile.ZipFile(fmu) as archive:
            assert check_model_description(archive.read("modelDescription.xml").decode()) == []


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_the_checker_names_each_broken_rule(description_text, case):
    from wmrgen.codegen._fmi_check import check_model_description
    pattern, replacement, problem = BROKEN[case]
    broken, count = re.subn(pattern, replacement, description_text, count=1, flags=re.S)
    assert count == 1, case
    problems = check_model_description(broken)
    assert any(problem in p for p in problems), problems


#: The external reference against the compiled path: the same graph of p_d, p_d' and
#: p_d'' evaluated outside and passed in, so equal to the last bit (0.0 measured); the
#: issue's bound.
EXTERNAL_ATOL = 1e-12


@pytest.mark.parametrize("name", exhaustive(["circle_proposed", "lemniscate_conventional"],
                                            fast=set()))  # the planner test runs in the fast tier
def test_the_external_reference_fed_from_outside_equals_the_compiled_path(name, tmp_path):
    assert _example_difference(_zoh(name), tmp_path / "c", reference="external") \
        <= EXTERNAL_ATOL
    header = (tmp_path / "c" / "wmr.h").read_text()
    assert "const double ref[6]" in header and "the planner's position" in header
    assert "wmr_path_example(&p, t, ref);" in (tmp_path / "c" / "main.c").read_text()


def _path_samples(scenario):
    """(x_d, y_d, x_d', y_d', x_d'', y_d'') of the scenario's path at every sample, by the
    path's own graph (the planner of the test)."""
    import casadi as ca
    from wmrgen.model._reference import path_derivatives
    a = scenario.assembly
    p, prm = a.symbols()
    t = ca.SX.sym("t")
    f = ca.Function("path", [t, p], [ca.vertcat(*path_derivatives(a.path, t, prm))])
    q = scenario.parameter_vector()
    return [f(k * scenario.dt, q).full().ravel() for k in range(scenario.n_steps + 1)]


def test_the_controller_fmu_follows_a_planner_given_as_inputs(tmp_path):
    scenario = _zoh("circle_proposed", 5.0)
    fmu = export_fmu(scenario, tmp_path / "planner.fmu", reference="external")
    controller = _Controller(fmu, tmp_path)
    names = ("planner.x", "planner.y", "planner.vx", "planner.vy", "planner.ax", "planner.ay")
    assert set(names) <= set(controller.vr)
    planned = _path_samples(scenario)
    rows = _loop_with_the_numpy_plant(controller, scenario, before=lambda k: controller.fmu.setReal(
        [controller.vr[n] for n in names], list(planned[k])))
    run = wmrgen.simulate(scenario)
    np.testing.assert_allclose(rows, np.column_stack([run.v, run.w]), rtol=0, atol=PLANT_ATOL)
    loop = export_fmu(scenario, tmp_path / "planner-loop.fmu", closed_loop=True,
                      reference="external")
    got = fmpy.simulate_fmu(str(loop), stop_time=5.0, output_interval=scenario.dt)
    assert np.max(np.abs(got["v"] - run.v)) <= EXTERNAL_ATOL


@slow  # a whole export through the command line
def test_the_cli_exports_with_the_pose_and_reference_options(tmp_path):
    from wmrgen.cli import main
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\n[time]\nt_end = 2.0\ncontrol = "zoh"\n')
    assert main(["export-c", str(scenario), "--out", str(tmp_path / "c"), "--pose", "axle",
                 "--reference", "external"]) == 0
    header = (tmp_path / "c" / "wmr.h").read_text()
    assert "the pose of the axle midpoint" in header and "const double ref[6]" in header


#: A program that runs two source FMUs compiled into it with the prefixes A_ and B_:
#: each closed loop to its stop time, printing each one's last v.
TWO_FMUS = r"""
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2FunctionTypes.h"
#define DECLARE(P) \
    fmi2InstantiateTYPE P##fmi2Instantiate; fmi2SetupExperimentTYPE P##fmi2SetupExperiment; \
    fmi2EnterInitializationModeTYPE P##fmi2EnterInitializationMode; \
    fmi2ExitInitializationModeTYPE P##fmi2ExitInitializationMode; \
    fmi2DoStepTYPE P##fmi2DoStep; fmi2GetRealTYPE P##fmi2GetReal; \
    fmi2FreeInstanceTYPE P##fmi2FreeInstance;
DECLARE(A_)
DECLARE(B_)
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)s; (void)c; fprintf(stderr, "%s: %s\n", n, m); }
#define RUN(P, GUID, VR_V) do { \
    fmi2CallbackFunctions cb = {logger, calloc, free, 0, 0}; \
    fmi2Component c = P##fmi2Instantiate(#P, fmi2CoSimulation, GUID, "", &cb, 0, 0); \
    fmi2ValueReference vr = VR_V; fmi2Real v = 0; long k; \
    if (!c || P##fmi2SetupExperiment(c, 0, 0, 0.0, 0, 0) || \
        P##fmi2EnterInitializationMode(c) || P##fmi2ExitInitializationMode(c)) return 1; \
    for (k = 0; k < STEPS; ++k) if (P##fmi2DoStep(c, k * DT, DT, 1)) return 2; \
    if (P##fmi2GetReal(c, &vr, 1, &v)) return 3; \
    printf("%.17g\n", v); P##fmi2FreeInstance(c); } while (0)
int main(void) {
    RUN(A_, GUID_A, VR_A);
    RUN(B_, GUID_B, VR_B);
    return 0;
}
"""


@slow  # two FMUs' sources compiled into one program
@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_two_source_fmus_with_prefixes_link_into_one_program(tmp_path):
    scenarios = {"A_": _zoh("circle_proposed", 2.0),
                 "B_": _zoh("circle_proposed", 2.0).with_values({"gains.kD": 1.5})}
    objects, defines = [], []
    for prefix, scenario in scenarios.items():
        fmu = export_fmu(scenario, tmp_path / f"{prefix}.fmu", closed_loop=True)
        fmpy.extract(str(fmu), unzipdir=str(tmp_path / prefix))
        description = fmpy.read_model_description(str(fmu))
        vr = next(v.valueReference for v in description.modelVariables if v.name == "v")
        defines += [f'-DGUID_{prefix[0]}="{description.guid}"', f"-DVR_{prefix[0]}={vr}"]
        sources = tmp_path / prefix / "sources"
        objects.append(tmp_path / f"{prefix}.o")
        subprocess.run(["cc", "-std=c99", "-O2", "-c", f"-DFMI2_FUNCTION_PREFIX={prefix}",
                        "-I", str(sources), str(sources / "fmu.c"), "-o", str(objects[-1])],
                       check=True, capture_output=True)
    (tmp_path / "two.c").write_text(TWO_FMUS)
    dt = scenarios["A_"].dt
    program = tmp_path / "two"
    subprocess.run(["cc", "-std=c99", "-O2", *defines, f"-DDT={dt!r}",
                    f"-DSTEPS={scenarios['A_'].n_steps}L", "-I", str(tmp_path / "A_" / "sources"),
                    str(tmp_path / "two.c"), *map(str, objects), "-lm", "-o", str(program)],
                   check=True, capture_output=True)
    printed = subprocess.run([str(program)], check=True, capture_output=True, text=True)
    got = [float(line) for line in printed.stdout.split()]
    expected = [float(wmrgen.simulate(s).v[-1]) for s in scenarios.values()]
    assert got == pytest.approx(expected, abs=1e-12) and got[0] != got[1]


def _units_of(fmu) -> dict[str, tuple]:
    """Each variable's (unit, BaseUnit exponents) by name."""
    root = _description(fmu)
    bases = {u.get("name"): tuple(sorted(u.find("BaseUnit").attrib.items()))
             for u in root.iter("Unit")}
    return {v.get("name"): (v[0].get("unit"), bases.get(v[0].get("unit")))
            for v in root.iter("ScalarVariable")}


@pytest.mark.parametrize("plant", exhaustive(["kinematic", "dynamic"], fast={"kinematic"}))
def test_the_controller_and_plant_fmus_connected_run_the_simulators_loop(plant, tmp_path):
    """A co-simulation master on fmpy: at each step the plant's pose goes to the
    controller, the controller's (v, w) to the plant; both step by dt."""
    from fmpy.fmi2 import FMU2Slave
    scenario = _zoh("circle_conventional", 5.0).with_values({"plant.kind": plant})
    files = {kind: export_fmu(scenario, tmp_path / f"{kind}.fmu", plant=kind == "plant")
             for kind in ("controller", "plant")}
    units = {kind: _units_of(f) for kind, f in files.items()}
    wires = [("plant", n, "controller", n) for n in ("x", "y", "theta")] + \
            [("controller", n, "plant", n) for n in ("v", "w")]
    for source, out, target, inp in wires:  # each connection: the same unit and BaseUnit
        assert units[source][out] == units[target][inp], (out, units[source][out])
    slaves, refs = {}, {}
    for kind, fmu in files.items():
        description = fmpy.read_model_description(str(fmu))
        refs[kind] = {v.name: v.valueReference for v in description.modelVariables}
        slave = FMU2Slave(guid=description.guid, modelIdentifier=description.coSimulation
                          .modelIdentifier, instanceName=kind,
                          unzipDirectory=fmpy.extract(str(fmu), unzipdir=str(tmp_path / kind)))
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slaves[kind] = slave
    get = lambda kind, names: slaves[kind].getReal([refs[kind][n] for n in names])
    put = lambda kind, names, values: slaves[kind].setReal([refs[kind][n] for n in names],
                                                           list(values))
    slaves["plant"].exitInitializationMode()
    put("controller", ("x", "y", "theta"), get("plant", ("x", "y", "theta")))
    slaves["controller"].exitInitializationMode()
    rows = []
    for k in range(scenario.n_steps + 1):
        pose = get("plant", ("x", "y", "theta"))
        put("controller", ("x", "y", "theta"), pose)
        u = get("controller", ("v", "w"))
        put("plant", ("v", "w"), u)
        rows.append([*pose, *u])
        for slave in slaves.values():
            slave.doStep(currentCommunicationPoint=k * scenario.dt,
                         communicationStepSize=scenario.dt)
    for slave in slaves.values():
        slave.terminate()
        slave.freeInstance()
    run = wmrgen.simulate(scenario)
    expected = np.column_stack([run.x, run.y, run.theta, run.v, run.w])
    assert np.max(np.abs(np.array(rows) - expected)) <= EXTERNAL_ATOL


def test_the_shipped_schema_validates_and_catches_what_it_should(description_text):
    pytest.importorskip("lxml")
    from wmrgen.codegen._fmi_check import schema_problems
    assert schema_problems(description_text) == []
    broken = description_text.replace('causality="input"', 'causality="sideways"', 1)
    assert any("causality" in p for p in schema_problems(broken))
