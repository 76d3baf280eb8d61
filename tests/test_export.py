"""wmrgen export-c: the standalone folder builds warning-free under gcc and clang,
runs clean under ASan/UBSan and valgrind, matches the simulator (zoh mode),
refuses bad parameters at run time with a distinct code per kind, is rendered from
the template files, and is written only into a new, empty or earlier export folder
(test_export_probe.py probes the C API's every error path)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.codegen import _export
from wmrgen.codegen._export import STRICT_FLAGS, export_c
from wmrgen.codegen._export_folder import MARKER, previous_export
from wmrgen.codegen._plan import export_plan
from wmrgen.codegen._templates import text_of
from wmrgen.errors import ExportError
from tiers import exhaustive, slow

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
TEMPLATES = files("wmrgen.codegen") / "templates"
#: Export against simulator: the same graph, generated twice; the issue's bound.
EQUIVALENCE_ATOL = 1e-12
STRICT = " ".join(("-O2", *STRICT_FLAGS))
SANITIZE = "-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"
#: A template placeholder ``@name@`` (``@@`` is the escape of a literal ``@``).
PLACEHOLDER = re.compile(r"@[a-z_][a-z0-9_]*@")
#: A repeated block of a template: ``@each name@`` lines ``@end@``.
BLOCK = re.compile(r"^@each [a-z_][a-z0-9_]*@\n.*?^@end@\n", re.MULTILINE | re.DOTALL)
#: Short horizon of the equivalence runs of the other structures.
SHORT = 5.0


def _zoh(name: str, t_end: float = 40.0) -> wmrgen.Scenario:
    """A bundled scenario run as the sampled controller export-c writes."""
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    return scenario.with_values({"time.control": "zoh", "time.t_end": t_end})


def _fields(scenario: wmrgen.Scenario) -> list[str]:
    """C names of the fields of the scenario's exported parameter struct, in the order of q."""
    return [e.c_name for e in export_plan(scenario).entries]


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed (.ci/run installs it)")
    return path


def _make(directory: Path, *arguments: str) -> subprocess.CompletedProcess:
    completed = subprocess.run(["make", "-C", str(directory), *arguments],
                               capture_output=True, text=True)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return completed


def _copy(export: Path, tmp_path: Path, label: str) -> Path:
    """A private copy of an export to build in (never build in a shared fixture folder:
    make would reuse its objects whatever the flags)."""
    folder = tmp_path / label
    shutil.copytree(export, folder)
    return folder


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _header(path: Path) -> str:
    return path.read_text().splitlines()[0]


@pytest.fixture(scope="module")
def circle_export(tmp_path_factory):
    directory = tmp_path_factory.mktemp("export") / "circle"
    export_c(_zoh("circle_proposed"), directory)
    return directory


@pytest.mark.parametrize("compiler", ["gcc", pytest.param("clang", marks=slow)])
def test_builds_without_warnings_and_matches_the_simulator(circle_export, tmp_path, compiler):
    cc = _tool(compiler)
    folder = _copy(circle_export, tmp_path, compiler)
    build = _make(folder, f"CC={cc}", f"CFLAGS={STRICT}", "run")
    assert "warning:" not in build.stderr.lower()  # -Werror fails the build anyway
    exported = _csv(folder / "trajectory.csv")
    result = wmrgen.simulate(_zoh("circle_proposed"))
    assert exported.shape == result.signals.shape
    assert np.max(np.abs(exported - result.signals)) <= EQUIVALENCE_ATOL
    assert _header(folder / "trajectory.csv") == ",".join(result.names)


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@slow
def test_runs_clean_under_address_and_undefined_behaviour_sanitizers(circle_export, tmp_path,
                                                                     compiler):
    cc = _tool(compiler)
    folder = _copy(circle_export, tmp_path, compiler)
    probe = subprocess.run([cc, "-fsanitize=address,undefined", "-x", "c", "-o",
                            str(tmp_path / "probe"), "-"], input="int main(void){return 0;}",
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"{compiler} has no sanitizer runtime here: {probe.stderr.strip()[:200]}")
    completed = _make(folder, f"CC={cc}", f"CFLAGS=-O1 -g {' '.join(STRICT_FLAGS)} {SANITIZE}",
                      f"LDFLAGS={SANITIZE}", "run")
    assert "runtime error" not in completed.stderr and "AddressSanitizer" not in completed.stderr


@slow
def test_valgrind_reports_no_errors_and_no_leaks(circle_export, tmp_path):
    valgrind = _tool("valgrind")
    folder = _copy(circle_export, tmp_path, "valgrind")
    _make(folder, "CFLAGS=-O1 -g -std=c99", "example")
    completed = subprocess.run([valgrind, "--error-exitcode=3", "--leak-check=full",
                                "--errors-for-leak-kinds=all", "./example", "vg.csv"],
                               cwd=folder, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in completed.stderr
    assert ("All heap blocks were freed" in completed.stderr
            or "in use at exit: 0 bytes" in completed.stderr)


@pytest.mark.parametrize("position", [[], pytest.param(["-fPIC"], marks=slow)],
                         ids=["default", "pic"])  # PIC puts relocated tables in .data.rel.ro
def test_no_allocation_and_no_mutable_global_state(circle_export, tmp_path, position):
    sources = [p for p in circle_export.iterdir() if p.suffix in (".c", ".h") and p.name != "main.c"]
    text = "\n".join(p.read_text() for p in sources)
    for word in ("malloc", "calloc", "realloc", "free("):
        assert word not in text
    cc = _tool("cc")
    size = _tool("size")
    objects = []
    for source in ("wmr.c", "wmr_generated_unit.c"):
        obj = tmp_path / source.replace(".c", ".o")
        subprocess.run([cc, "-O2", "-std=c99", *position, "-c", "-o", str(obj),
                        str(circle_export / source)], check=True, cwd=circle_export)
        objects.append(str(obj))
    rows = subprocess.run([size, *objects], check=True, capture_output=True, text=True).stdout
    for line in rows.splitlines()[1:]:
        text_bytes, data, bss = (int(v) for v in line.split()[:3])
        assert data == 0 and bss == 0, line  # no writable globals at all


@slow
def test_cmake_builds_the_example(circle_export, tmp_path):
    cmake = _tool("cmake")
    folder = _copy(circle_export, tmp_path, "cmake")
    for command in ([cmake, "-S", str(folder), "-B", str(folder / "build")],
                    [cmake, "--build", str(folder / "build")]):
        completed = subprocess.run(command, capture_output=True, text=True)
        assert completed.returncode == 0, completed.stdout + completed.stderr
    subprocess.run([str(folder / "build" / "example"), str(folder / "t.csv")], check=True)
    assert _csv(folder / "t.csv").shape[1] == 19  # BFLBC records e_D_norm


#: (name, CSV columns): one case per law, path kind and slip model.
OTHER_EXPORTS = [
    ("straight_proposed", 19),
    ("circle_conventional", 18),  # BC has no normalised error: no e_D_norm column
    ("circle_bflbc_r0", 19),  # r = 0, no compensation
    ("circle_proposed_no_disturbance", 19),  # no slip terms in the graph
    ("lemniscate_proposed", 19),  # each path kind is baked into the C
    ("lemniscate_conventional", 18),
    ("waypoints_loop", 19),  # the spline's coefficients are constants of the code
    ("expression_wave", 19),
    ("circle_point", 18),  # the point law records no signal of its own
    ("straight_point_no_disturbance", 18),
]


@pytest.mark.parametrize("name, n_columns", exhaustive(
    {f"{name}-{n}": (name, n) for name, n in OTHER_EXPORTS},
    fast={"circle_conventional-18"}, unpack=True))
def test_other_laws_paths_and_slip_models_match_the_simulator(name, n_columns, tmp_path):
    _example_matches_the_simulator(_zoh(name, t_end=SHORT), tmp_path / name, n_columns)


def _example_matches_the_simulator(scenario, folder: Path, n_columns: int) -> None:
    """export-c of ``scenario`` into ``folder``, built strict and run: its CSV is the run
    of ``wmrgen sim``, column for column."""
    export_c(scenario, folder)
    _make(folder, f"CFLAGS={STRICT}", "run")
    exported = _csv(folder / "trajectory.csv")
    result = wmrgen.simulate(scenario)
    assert _header(folder / "trajectory.csv") == ",".join(result.names)
    assert exported.shape == result.signals.shape == (scenario.n_steps + 1, n_columns)
    assert np.max(np.abs(exported - result.signals)) <= EQUIVALENCE_ATOL


@pytest.mark.parametrize("plant, n_columns", exhaustive({"actuated-23": ("actuated", 23),
                                                          "dynamic-27": ("dynamic", 27)},
                                                         fast={"actuated-23"}, unpack=True))
def test_the_example_runs_the_scenarios_plant_as_the_simulator_does(plant, n_columns, tmp_path):
    """The example plant is the scenario's: its states, limits and recorded signals."""
    scenario = _zoh("circle_bflbc_no_ndob", t_end=SHORT).with_values({"plant.kind": plant})
    _example_matches_the_simulator(scenario, tmp_path / plant, n_columns)
    header = (tmp_path / plant / "wmr.h").read_text()
    assert "plant_tau" in header or "plant_mass" in header  # its numbers are fields of the struct


@pytest.mark.parametrize("values, message", [
    ({"plant.kind": "mujoco", "disturbance.model": "none"}, "the plant runs in MuJoCo"),
    ({"sensor.noise": True}, "the sensor's noise and delay are not in the exported controller")])
def test_a_plant_or_sensor_the_c_cannot_hold_is_refused_by_name(values, message, tmp_path):
    if values.get("plant.kind") == "mujoco":
        pytest.importorskip("mujoco")
    with pytest.raises(ExportError, match=message):
        export_c(_zoh("circle_proposed", t_end=SHORT).with_values(values), tmp_path / "x")
    assert not (tmp_path / "x").exists()


# -- the parameter struct ---------------------------------------------------------------

def _defaults(source: str) -> dict[str, float]:
    """The assignments of wmr_params_default in wmr.c, by field."""
    return {name: float(value)
            for name, value in re.findall(r"^    p->(\w+) = ([^;]+);$", source, re.MULTILINE)}


@pytest.mark.parametrize("name, present, absent", [
    ("circle_proposed", {"gains_kD", "gains_T", "normaliser_E", "observer_L", "observer_C_0",
                         "observer_C_1", "path_radius", "path_center_0", "robot_r", "time_dt",
                         "disturbance_scale"},
     {"gains_k1", "path_velocity_0", "path_start_0", "controller_ndob", "controller_law",
      "path_kind", "time_t_end", "time_control", "robot_initial_pose_0"}),
    ("circle_conventional", {"gains_k1", "gains_k2", "gains_k3", "observer_L"},
     {"gains_kD", "normaliser_E", "observer_C_0"}),  # no compensation: no C
    ("straight_proposed", {"path_start_0", "path_velocity_1", "gains_kD"},
     {"path_radius", "path_omega", "path_center_0"}),
    ("circle_proposed_no_disturbance", {"robot_r", "gains_kD"}, {"disturbance_scale"}),
    ("lemniscate_proposed", {"path_half_width", "path_omega", "path_phase", "path_center_1"},
     {"path_radius"}),
    # the points, their timing and the expressions are structure: constants of the C
    ("waypoints_loop", {"gains_kD", "robot_r"},
     {"path_points_0_0", "path_speed", "path_times_0", "path_closed", "path_radius"}),
    ("expression_wave", {"gains_kD", "robot_r"}, {"path_x", "path_y", "path_radius"}),
])
def test_struct_fields_are_the_structures_entries(name, present, absent):
    scenario = _zoh(name)
    fields = _fields(scenario)
    assert fields == [e.c_name for e in scenario.assembly.entries]
    assert present <= set(fields) and not absent & set(fields)


def test_struct_holds_the_scenarios_numbers(circle_export):
    scenario = _zoh("circle_proposed")
    header = (circle_export / "wmr.h").read_text()
    fields = _fields(scenario)
    for name in fields:
        assert f"double {name};" in header
    defaults = _defaults((circle_export / "wmr.c").read_text())
    assert defaults == dict(zip(fields, scenario.parameter_vector()))  # repr round-trips exactly
    assert defaults["gains_kD"] == 3.0 and defaults["observer_L"] == 28.0


def test_struct_defaults_follow_a_changed_scenario(tmp_path):
    scenario = _zoh("circle_proposed", t_end=SHORT).with_values(
        {"gains.kD": 2.25, "observer.C[1]": 0.7, "path.phase": 0.1})
    export_c(scenario, tmp_path / "changed")
    defaults = _defaults((tmp_path / "changed" / "wmr.c").read_text())
    assert defaults == dict(zip(_fields(scenario), scenario.parameter_vector()))
    assert (defaults["gains_kD"], defaults["observer_C_1"], defaults["path_phase"]) == (2.25, 0.7, 0.1)
    assert "#define N_STEPS 500L" in (tmp_path / "changed" / "main.c").read_text()


def _parameter_rows(readme: str) -> list[str]:
    start = readme.index("### Parameters (`wmr_params`)")
    table = readme[start:readme.index("Constraints between fields", start)]
    return [line for line in table.splitlines() if line.startswith("| `")]


def test_readme_has_the_stack_and_size_and_the_parameter_table(circle_export):
    readme = (circle_export / "README.md").read_text()
    assert "bytes** of stack" in readme and "| `wmr.o` |" in readme
    assert "| `wmr_generated_unit.o` |" in readme
    rows = _parameter_rows(readme)
    entries = _zoh("circle_proposed").assembly.entries
    assert len(rows) == len(entries)
    for row, entry in zip(rows, entries):
        assert row.startswith(f"| `{entry.c_name}` | `{entry.name}` | {entry.parameter.unit} | ")
        assert row.endswith(f"| {entry.parameter.rule.text} |")
    assert "`E * slope >= 2`" in readme and "`robot.r != 0`" in readme
    assert "| `e_D_norm` | m |" in readme  # the law's own output


def test_readme_parameter_rows_have_five_cells(circle_export):
    rows = _parameter_rows((circle_export / "README.md").read_text())
    cells = [len(re.split(r"(?<!\\)\|", row)) - 2 for row in rows]
    assert cells == [5] * len(rows)


# -- the files come from the templates ----------------------------------------------------

#: Template -> the written file it renders to (None: rendered into another file).
RENDERED_TO = {"wmr.h.in": "wmr.h", "wmr.c.in": "wmr.c", "main.c.in": "main.c",
               "unit.c.in": "wmr_generated_unit.c", "Makefile.in": "Makefile",
               "CMakeLists.txt.in": "CMakeLists.txt", "README.md.in": "README.md",
               "size.md.in": None}
#: Templates of other renderings: the code generator's own, for every build
#: (test_fast_tanh); export-fmu's (test_fmu); the batch kernels' (test_batch).
ELSEWHERE = ("tanh.c.in", "fmu.c.in", "modelDescription.xml.in", "batch_metrics.c.in",
             "batch_simulator.c.in", "simulate.c.in")  # the last: the library's run loop


def _template_pattern(name: str) -> re.Pattern:
    """The template's literal text, with each placeholder (and each repeated block)
    matching anything."""
    pieces = [re.escape(piece.replace("@@", "@")) for part in BLOCK.split(text_of(name))
              for piece in PLACEHOLDER.split(part)]
    return re.compile("(.*?)".join(pieces), re.DOTALL)


def test_every_template_is_used_and_renders_a_written_file(tmp_path, monkeypatch):
    templates = sorted(p.name for p in TEMPLATES.iterdir() if p.name.endswith(".in"))
    assert sorted([*RENDERED_TO, *ELSEWHERE]) == templates
    used = []
    render = _export.render

    def recording(template, /, **context):
        used.append(template)
        return render(template, **context)

    monkeypatch.setattr(_export, "render", recording)
    scenario = _zoh("circle_proposed", t_end=SHORT)
    export_c(scenario, tmp_path / "out")
    assert sorted(set(used)) == [t for t in templates if t not in ELSEWHERE]
    written = {p.name: p.read_text() for p in (tmp_path / "out").iterdir()}
    assert sum(bool(_template_pattern("tanh.c.in").search(text)) for text in written.values()) == 1
    for template, target in RENDERED_TO.items():
        if target is not None:
            assert _template_pattern(template).fullmatch(written[target]), template
    functions = export_plan(scenario).functions  # one runner per exported function
    assert written["wmr.c"].count("\nstatic int run_") == len(functions)
    assert all(f"\nstatic int run_{f.name()}(const wmr_params *p," in written["wmr.c"]
               for f in functions)
    assert _template_pattern("size.md.in").search(written["README.md"])


def test_no_placeholder_survives_in_the_written_files(circle_export):
    for path in circle_export.iterdir():
        assert not PLACEHOLDER.search(path.read_text()), path.name
    assert "-c -o $@ $<" in (circle_export / "Makefile").read_text()  # '@@' is a literal '@'


# -- command line -------------------------------------------------------------------------

def test_cli_writes_the_folder_and_rejects_a_bad_scenario(tmp_path, capsys):
    assert main(["export-c", str(SCENARIOS / "circle_proposed.toml"), "--out",
                 str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "wmr.h").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nr = 0.0\n")
    # exit status 1 for a scenario error (was 2 before the command-line rework)
    assert main(["export-c", str(bad), "--out", str(tmp_path / "bad")]) == 1
    err = capsys.readouterr().err
    assert "wmrgen: error:" in err and "controller.ndob" in err
    assert not (tmp_path / "bad").exists()


def test_failed_measurement_is_an_error_and_leaves_the_folder_alone(tmp_path, capsys):
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    code = main(["export-c", str(SCENARIOS / "circle_proposed.toml"), "--out", str(target),
                 "--compiler", "/bin/false", "--force"])
    assert code == 1  # a build error (was 2 before the command-line rework)
    assert "measuring wmr.c with /bin/false failed" in capsys.readouterr().err
    assert sorted(p.name for p in target.iterdir()) == ["keep.txt"]


@pytest.mark.parametrize("edit, message, rows", [
    ("wmr_params_default(&p);\n", "wmr_init failed at t = 0: WMR_ERR_PARAM_RANGE (2), "
     "parameter gains_T", None),
    pytest.param("const double t = (double)k * p.time_dt;\n", "wmr_step failed at t = 0.03: "
                 "WMR_ERR_PARAM_CONSTRAINT (3), parameter normaliser_slope", 3,
                 marks=slow),  # the same stop, from wmr_step
])
def test_the_example_stops_naming_the_code_and_the_field(circle_export, tmp_path, edit, message,
                                                         rows):
    """main.c with a parameter spoilt before wmr_init (gains_T = 0) or at the fourth sample
    (E slope = 1 < 2): it stops with exit status 1 and names the call, code and field."""
    folder = _copy(circle_export, tmp_path, "spoilt")
    main_c = (folder / "main.c").read_text()
    spoil = ("p.gains_T = 0.0;\n" if rows is None
             else "        if (k == 3) p.normaliser_slope = 1.0;\n")
    assert main_c.count(edit) == 1
    (folder / "main.c").write_text(main_c.replace(edit, edit + spoil))
    _make(folder, f"CFLAGS={STRICT}", "example")
    completed = subprocess.run(["./example", "t.csv"], cwd=folder, capture_output=True, text=True)
    assert completed.returncode == 1 and completed.stderr.strip() == message
    if rows is not None:  # the samples before the error were written
        assert _csv(folder / "t.csv").shape[0] == rows


# -- the output folder ----------------------------------------------------------------------

def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("n_foreign, shown, more", [
    (1, ["a.txt"], None),
    (7, ["a.txt", "b.txt", "c.txt", "d.txt", "e.txt"], "and 2 more"),  # at most five named
])
def test_a_foreign_folder_is_refused_and_left_alone(tmp_path, n_foreign, shown, more):
    target = tmp_path / "mine"
    target.mkdir()
    for i in range(n_foreign):
        (target / f"{'abcdefg'[i]}.txt").write_text(str(i))
    before = _listing(target)
    with pytest.raises(ExportError, match=rf"{re.escape(str(target))} is not empty and "
                       r"was not written by export-c \(it holds ") as error:
        export_c(_zoh("circle_proposed", t_end=SHORT), target)
    message = str(error.value)
    assert all(name in message for name in shown) and "f.txt" not in message
    assert (more in message) if more else "more" not in message
    assert "pass force=True to write into it" in message  # Python's words (CLI: --force)
    assert _listing(target) == before  # nothing written, not even the marker


def test_a_file_in_place_of_the_folder_is_refused(tmp_path):
    (tmp_path / "out").write_text("a file")
    with pytest.raises(ExportError, match="exists and is not a folder"):
        export_c(_zoh("circle_proposed", t_end=SHORT), tmp_path / "out")


def test_reexport_replaces_only_its_own_files(tmp_path):
    target = tmp_path / "ctrl"
    written = export_c(_zoh("circle_proposed", t_end=SHORT), target)
    names = sorted(p.name for p in written)
    assert previous_export(target) == names
    assert json.loads((target / MARKER).read_text())["scenario"] == "circle_proposed"
    (target / "notes.txt").write_text("mine")  # the user's files, and a build's
    (target / "trajectory.csv").write_text("t\n")
    (target / "wmr.c").write_text("edited")
    export_c(_zoh("circle_conventional", t_end=SHORT), target)  # another scenario, same folder
    assert (target / "notes.txt").read_text() == "mine"
    assert (target / "trajectory.csv").read_text() == "t\n"
    assert "wmr_step" in (target / "wmr.c").read_text()
    assert json.loads((target / MARKER).read_text())["scenario"] == "circle_conventional"
    assert previous_export(target) == names


def test_a_file_the_earlier_export_wrote_and_this_one_does_not_is_removed(tmp_path):
    target = tmp_path / "ctrl"
    export_c(_zoh("circle_proposed", t_end=SHORT), target)
    record = json.loads((target / MARKER).read_text())
    (target / "old_generated.c").write_text("stale")
    (target / "outside.c").write_text("kept")
    record["files"] += ["old_generated.c"]
    (target / MARKER).write_text(json.dumps(record))
    export_c(_zoh("circle_proposed", t_end=SHORT), target)
    assert not (target / "old_generated.c").exists() and (target / "outside.c").exists()


@pytest.mark.parametrize("files", [["../escape.c"], "wmr.c", [3]])
def test_a_marker_naming_other_paths_is_no_marker(tmp_path, files):
    target = tmp_path / "ctrl"
    target.mkdir()
    (tmp_path / "escape.c").write_text("outside the folder")
    (target / MARKER).write_text(json.dumps({"scenario": "x", "files": files}))
    assert previous_export(target) is None
    with pytest.raises(ExportError, match="not written by export-c"):
        export_c(_zoh("circle_proposed", t_end=SHORT), target)
    assert (tmp_path / "escape.c").exists()


def test_force_writes_into_a_foreign_folder_and_keeps_the_other_files(tmp_path, capsys):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    (target / "wmr.h").write_text("an old header")
    arguments = ["export-c", str(SCENARIOS / "circle_proposed.toml"), "--out", str(target)]
    assert main(arguments) == 1
    err = capsys.readouterr().err
    # changed on purpose: the library's ExportError as it is, no "export-c:" relabel
    assert err.startswith(f"wmrgen: error: {target} is not empty")
    assert "keep.txt, wmr.h" in err and "or pass --force to write into it" in err
    assert "force=True" not in err  # the command names its option, Python its argument
    with pytest.raises(ExportError, match="or pass force=True to write into it"):
        export_c(wmrgen.load_scenario(SCENARIOS / "circle_proposed.toml"), target)
    assert main([*arguments, "--force"]) == 0
    assert (target / "keep.txt").read_text() == "mine"
    assert "wmr_step" in (target / "wmr.h").read_text()
    assert "keep.txt" not in previous_export(target)
    assert main(arguments) == 0  # written by export-c now: no --force needed


# -- run-time parameter check ---------------------------------------------------------------

#: Return codes of the exported API: stable values, documented in wmr.h and the README.
OK, NOT_FINITE, RANGE, CONSTRAINT = 0, 1, 2, 3

#: (field, C value, code): one change of the scenario's defaults before the second sample;
#: a failing code reports the changed field.
CIRCLE_CASES = [
    ("robot_r", "0.0", CONSTRAINT),  # det g = r: the composite law divides by it
    ("robot_r", "-0.5", RANGE),  # robot.r >= 0 on its own
    ("robot_r", "0.5", OK),  # any r > 0 is fine
    ("normaliser_E", "0.0", RANGE),
    ("normaliser_slope", "1.5", CONSTRAINT),  # E slope = 1.5 < 2: n'(0) = 1 unreachable
    ("gains_T", "0.0", RANGE),
    ("gains_kD", "-1.0", RANGE),
    ("gains_kL", "NAN", NOT_FINITE),
    ("path_radius", "INFINITY", NOT_FINITE),
    ("path_omega", "0.0", RANGE),
    ("path_center_0", "NAN", NOT_FINITE),  # no range, but it must be a number
    ("time_dt", "0.0", RANGE),
    ("observer_L", "-28.0", RANGE),
    ("observer_C_0", "-1.3", RANGE),
    ("disturbance_scale", "-0.1", RANGE),
    ("gains_kD", "2.0", OK),
]
R0_CASES = [("robot_r", "0.0", OK),  # without compensation r = 0 is the unicycle
            ("gains_T", "0.0", RANGE)]


def _harness(export: Path, tmp_path: Path, cases) -> Path:
    """A program that steps once with the defaults, applies case argv[1], and prints
    wmr_params_check's code and field name, wmr_step's code and whether the observer
    state changed."""
    folder = _copy(export, tmp_path, "harness")
    switch = "".join(f"    case {i}: p.{field} = {value}; break;\n"
                     for i, (field, value, _) in enumerate(cases))
    (folder / "check.c").write_text(
        "#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n"
        '#include "wmr.h"\n'
        "int main(int argc, char **argv) {\n"
        "    wmr_params p; wmr_observer obs; wmr_output out;\n"
        "    const double pose[3] = {0.0, 0.6, 0.0};\n"
        "    wmr_observer before;\n"
        "    int check, step, field;\n"
        "    if (argc != 2) return 10;\n"
        "    wmr_params_default(&p);\n"
        "    if (wmr_init(&obs, &p, pose) != WMR_OK) return 11;\n"
        "    if (wmr_step(&obs, &p, 0.0, pose, &out) != WMR_OK) return 11;\n"
        "    before = obs;\n"
        "    switch (atoi(argv[1])) {\n"
        f"{switch}"
        "    default: return 12;\n"
        "    }\n"
        "    check = wmr_params_check(&p, &field);\n"
        "    step = wmr_step(&obs, &p, 0.01, pose, &out);\n"
        '    printf("%d %s %d %d\\n", check, wmr_param_name(field), step,\n'
        "           memcmp(&before, &obs, sizeof obs) != 0);\n"
        "    return 0;\n"
        "}\n")
    cc = _tool("cc")
    subprocess.run([cc, *STRICT_FLAGS, "-o", "check", "check.c", "wmr.c", "wmr_generated_unit.c",
                    "-lm"], cwd=folder, check=True)
    return folder / "check"


def _outcome(harness: Path, cases, case) -> tuple[int, str, int, bool]:
    completed = subprocess.run([str(harness), str(cases.index(case))], capture_output=True,
                               text=True, check=True)
    check, field, step, changed = completed.stdout.split()
    return int(check), field, int(step), bool(int(changed))


def _expected(case) -> tuple[int, str, int, bool]:
    """(check code, field name, step code, observer changed) of a case."""
    field, _, code = case
    return (OK, "(none)", OK, True) if code == OK else (code, field, code, False)


@pytest.fixture(scope="module")
def circle_harness(circle_export, tmp_path_factory):
    return _harness(circle_export, tmp_path_factory.mktemp("harness"), CIRCLE_CASES)


@pytest.mark.parametrize("case", CIRCLE_CASES, ids=[f"{f}={v}" for f, v, _ in CIRCLE_CASES])
def test_wmr_step_refuses_parameters_outside_their_range(circle_harness, case):
    """A distinct code per kind of failure, naming the changed field (r = 0 with
    compensation, which would divide by det g = r, breaks a constraint): nothing
    computed, observer unchanged."""
    assert _outcome(circle_harness, CIRCLE_CASES, case) == _expected(case)


@pytest.fixture(scope="module")
def r0_harness(tmp_path_factory):
    directory = tmp_path_factory.mktemp("r0")
    export_c(_zoh("circle_bflbc_r0", t_end=SHORT), directory / "export")
    return _harness(directory / "export", directory, R0_CASES)


@pytest.mark.parametrize("case", R0_CASES, ids=[f"{f}={v}" for f, v, _ in R0_CASES])
def test_wmr_step_accepts_r_zero_without_compensation(r0_harness, case):
    """No compensation, no constraint on r: the r = 0 export runs (its own default)."""
    assert "observer_C_0" not in _fields(_zoh("circle_bflbc_r0"))
    assert _outcome(r0_harness, R0_CASES, case) == _expected(case)


# -- one plan, rendered ------------------------------------------------------------------

def test_one_plan_makes_the_checks_of_an_export(tmp_path, monkeypatch):
    """The checks are built once per export: the C switch and the flags of
    wmr_params_valid come from the same list."""
    from wmrgen.codegen import _plan

    calls = []
    original = _plan.param_checks
    monkeypatch.setattr(_plan, "param_checks", lambda *a: calls.append(1) or original(*a))
    export_c(_zoh("circle_proposed", t_end=SHORT), tmp_path / "out")
    assert len(calls) == 1


@pytest.mark.parametrize("field, value, code", [
    ("gains_T", 0.0, "WMR_ERR_PARAM_RANGE"), ("path_center_0", float("nan"),
                                               "WMR_ERR_PARAM_NOT_FINITE"),
    ("normaliser_slope", 1.5, "WMR_ERR_PARAM_CONSTRAINT"), ("robot_r", -0.0,
                                                             "WMR_ERR_PARAM_CONSTRAINT")])
def test_the_first_failing_flag_is_the_check_of_the_spoilt_field(field, value, code):
    plan = export_plan(_zoh("circle_proposed"))
    q = np.array(plan.defaults)
    fields = [e.c_name for e in plan.entries]
    valid = np.ravel(np.array(plan.function("wmr_params_valid")(q)))
    assert valid.shape == (len(plan.checks),) and np.all(valid == 1.0)
    q[fields.index(field)] = value
    first = int(np.argmin(np.ravel(np.array(plan.function("wmr_params_valid")(q))) == 1.0))
    check = plan.checks[first]
    assert (check.code, fields[check.field]) == (code, field)


def test_no_range_check_for_a_field_whose_only_rule_is_finiteness():
    """FINITE is the NOT_FINITE check itself: a second flag for it could never fail."""
    from wmrgen.spec import FINITE

    plan = export_plan(_zoh("circle_proposed"))
    ranged = [plan.entries[k.field] for k in plan.checks if k.code == "WMR_ERR_PARAM_RANGE"]
    assert ranged and all(e.parameter.rule is not FINITE for e in ranged)
    free = [e for e in plan.entries if e.parameter.rule is FINITE]
    assert {e.c_name for e in free} >= {"path_center_0", "path_center_1", "path_phase"}
    assert len(plan.checks) == 2 * len(plan.entries) - len(free) + 2  # two constraints


def test_the_outputs_and_columns_are_the_signal_declarations(circle_export):
    plan = export_plan(_zoh("circle_proposed"))
    readme = (circle_export / "README.md").read_text()
    table = readme[readme.index("### Outputs (`wmr_output`)"):readme.index("## Size")]
    rows = [line for line in table.splitlines() if line.startswith("| `")]
    assert [row.split("`")[1] for row in rows] == [m.declarator for m in plan.members]
    assert [s.name for s in plan.outputs] == ["v", "w", "d_hat_x", "d_hat_y", "e_D", "e_L",
                                              "e_theta", "e_D_norm", "x_d", "y_d", "theta_d",
                                              "v_r", "w_r"]
    for member, row in zip(plan.members, rows):
        assert all(s.meaning.replace("|", "\\|") in row for s in member.signals), row
    header = (circle_export / "wmr.h").read_text()
    assert all(f"double {m.declarator};" in header for m in plan.members)
    names = [plan.c_value(s, "out", "pose") for s in plan.signals]
    assert names[:6] == ["t", "pose[0]", "pose[1]", "pose[2]", "out.v", "out.w"]
    assert "out.ref[3]" == names[[s.name for s in plan.signals].index("v_r")]


def test_a_template_block_is_repeated_per_item_and_blocks_do_not_nest():
    from wmrgen.codegen._templates import fill

    text = "head @x@\n@each rows@\n  @name@=@x@@@\n@end@\ntail\n"
    assert fill(text, {"x": 1, "rows": [{"name": "a"}, {"name": "b", "x": 2}]}) == \
        "head 1\n  a=1@\n  b=2@\ntail\n"
    assert fill(text, {"x": "@y@", "rows": []}) == "head @y@\ntail\n"  # values are not re-read
    with pytest.raises(KeyError):
        fill(text, {"rows": [{"name": "a"}]})  # no value for @x@
    with pytest.raises(ValueError, match="blocks do not nest"):
        fill("@each a@\n@each b@\n@end@\n@end@\n", {"a": [{}], "b": []})


@slow  # three measurements of their own
def test_the_same_c_is_measured_once_and_changed_c_again(tmp_path, monkeypatch):
    from wmrgen.codegen import _measure

    calls = []
    real = _measure._measure
    monkeypatch.setattr(_measure, "_measured", {})
    monkeypatch.setattr(_measure, "_measure", lambda *a: calls.append(a) or real(*a))
    scenario = _zoh("circle_proposed", t_end=SHORT)
    export_c(scenario, tmp_path / "a")
    export_c(scenario, tmp_path / "b")  # the same C: measured once
    assert len(calls) == 1
    assert (tmp_path / "a" / "README.md").read_text() == (tmp_path / "b" / "README.md").read_text()
    export_c(_zoh("circle_conventional", t_end=SHORT), tmp_path / "c")  # other C: measured
    assert len(calls) == 2
