"""wmrgen export-c: the standalone folder builds warning-free under gcc and clang,
runs clean under ASan/UBSan and valgrind, and matches the simulator (zoh mode)."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from wmrgen.cli import main
from wmrgen.export import STRICT_FLAGS, export_c, struct_fields
from wmrgen.parameters import TimeGrid

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: Export against simulator: the same graph, generated twice; the issue's bound.
EQUIVALENCE_ATOL = 1e-12
STRICT = " ".join(("-O2", *STRICT_FLAGS))
SANITIZE = "-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"


def _zoh(name: str, t_end: float = 40.0):
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    return dataclasses.replace(scenario, time=TimeGrid(t_end=t_end, dt=0.01, control="zoh"))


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


@pytest.fixture(scope="module")
def circle_export(tmp_path_factory):
    directory = tmp_path_factory.mktemp("export") / "circle"
    export_c(_zoh("circle_proposed"), directory)
    return directory


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_builds_without_warnings_and_matches_the_simulator(circle_export, tmp_path, compiler,
                                                           library):
    cc = _tool(compiler)
    folder = tmp_path / compiler
    shutil.copytree(circle_export, folder)
    build = _make(folder, f"CC={cc}", f"CFLAGS={STRICT}", "run")
    assert "warning:" not in build.stderr.lower()  # -Werror fails the build anyway
    exported = _csv(folder / "trajectory.csv")
    simulated = wmrgen.simulate(_zoh("circle_proposed"), library).signals
    assert exported.shape == simulated.shape
    assert np.max(np.abs(exported - simulated)) <= EQUIVALENCE_ATOL
    header = (folder / "trajectory.csv").read_text().splitlines()[0]
    assert header == ",".join(wmrgen.parameters.SIGNAL_NAMES)


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_runs_clean_under_address_and_undefined_behaviour_sanitizers(circle_export, tmp_path,
                                                                     compiler):
    cc = _tool(compiler)
    folder = tmp_path / compiler
    shutil.copytree(circle_export, folder)
    probe = subprocess.run([cc, "-fsanitize=address,undefined", "-x", "c", "-o",
                            str(tmp_path / "probe"), "-"], input="int main(void){return 0;}",
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"{compiler} has no sanitizer runtime here: {probe.stderr.strip()[:200]}")
    completed = _make(folder, f"CC={cc}", f"CFLAGS=-O1 -g {' '.join(STRICT_FLAGS)} {SANITIZE}",
                      f"LDFLAGS={SANITIZE}", "run")
    assert "runtime error" not in completed.stderr and "AddressSanitizer" not in completed.stderr


def test_valgrind_reports_no_errors_and_no_leaks(circle_export, tmp_path):
    valgrind = _tool("valgrind")
    folder = tmp_path / "valgrind"
    shutil.copytree(circle_export, folder)
    _make(folder, "CFLAGS=-O1 -g -std=c99", "example")
    completed = subprocess.run([valgrind, "--error-exitcode=3", "--leak-check=full",
                                "--errors-for-leak-kinds=all", "./example", "vg.csv"],
                               cwd=folder, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in completed.stderr
    assert "All heap blocks were freed" in completed.stderr or "in use at exit: 0 bytes" in completed.stderr


def test_no_allocation_and_no_mutable_global_state(circle_export, tmp_path):
    sources = [p for p in circle_export.iterdir() if p.suffix in (".c", ".h") and p.name != "main.c"]
    text = "\n".join(p.read_text() for p in sources)
    for word in ("malloc", "calloc", "realloc", "free("):
        assert word not in text
    cc = _tool("cc")
    size = _tool("size")
    objects = []
    for source in ("wmr.c", "wmr_generated_unit.c"):
        obj = tmp_path / source.replace(".c", ".o")
        subprocess.run([cc, "-O2", "-std=c99", "-c", "-o", str(obj), str(circle_export / source)],
                       check=True, cwd=circle_export)
        objects.append(str(obj))
    rows = subprocess.run([size, *objects], check=True, capture_output=True, text=True).stdout
    for line in rows.splitlines()[1:]:
        text_bytes, data, bss = (int(v) for v in line.split()[:3])
        assert data == 0 and bss == 0, line  # no writable globals at all


def test_cmake_builds_the_example(circle_export, tmp_path):
    cmake = _tool("cmake")
    folder = tmp_path / "cmake"
    shutil.copytree(circle_export, folder)
    for command in ([cmake, "-S", str(folder), "-B", str(folder / "build")],
                    [cmake, "--build", str(folder / "build")]):
        completed = subprocess.run(command, capture_output=True, text=True)
        assert completed.returncode == 0, completed.stdout + completed.stderr
    subprocess.run([str(folder / "build" / "example"), str(folder / "t.csv")], check=True)
    assert _csv(folder / "t.csv").shape[1] == 19


@pytest.mark.parametrize("name", ["straight_proposed", "circle_conventional", "circle_bflbc_r0"])
def test_other_laws_and_paths_match_the_simulator(name, tmp_path, library):
    scenario = _zoh(name, t_end=5.0)
    export_c(scenario, tmp_path / name)
    _make(tmp_path / name, f"CFLAGS={STRICT}", "run")
    exported = _csv(tmp_path / name / "trajectory.csv")
    simulated = wmrgen.simulate(scenario, library).signals
    assert np.max(np.abs(exported - simulated)) <= EQUIVALENCE_ATOL


def test_struct_holds_the_scenario_numbers_and_drops_structural_ones(circle_export):
    header = (circle_export / "wmr.h").read_text()
    source = (circle_export / "wmr.c").read_text()
    fields = struct_fields(_zoh("circle_proposed"))
    assert "path_vx" not in fields and "use_bflbc" not in fields and "path_radius" in fields
    for name in fields:
        assert f"double {name};" in header
    assert "p->kD = 3.0;" in source and "p->L = 28.0;" in source
    readme = (circle_export / "README.md").read_text()
    assert "bytes** of stack" in readme and "| `wmr.o` |" in readme


def test_cli_writes_the_folder_and_rejects_a_bad_scenario(tmp_path, capsys):
    assert main(["export-c", str(SCENARIOS / "circle_proposed.toml"), "--out",
                 str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "wmr.h").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nr = 0.0\n")
    assert main(["export-c", str(bad), "--out", str(tmp_path / "bad")]) == 2
    assert "controller.ndob" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_wmr_step_refuses_r_zero_for_the_composite_law(circle_export, tmp_path):
    """A runtime p.r = 0 would divide by det g = r: wmr_step returns 2 instead of inf."""
    folder = tmp_path / "r0"
    shutil.copytree(circle_export, folder)
    (folder / "r0.c").write_text(
        '#include "wmr.h"\n'
        "int main(void) {\n"
        "    wmr_params p; wmr_observer obs; wmr_output out; const double pose[3] = {0, 0.6, 0};\n"
        "    wmr_params_default(&p); wmr_init(&obs, &p, pose);\n"
        "    if (wmr_step(&obs, &p, 0.0, pose, &out) != 0) return 1;\n"
        "    p.r = 0.0;\n"
        "    return wmr_step(&obs, &p, 0.01, pose, &out) == 2 ? 0 : 1;\n"
        "}\n")
    cc = _tool("cc")
    subprocess.run([cc, "-std=c99", *STRICT_FLAGS[1:], "-o", "r0", "r0.c", "wmr.c",
                    "wmr_generated_unit.c", "-lm"], cwd=folder, check=True)
    assert subprocess.run(["./r0"], cwd=folder).returncode == 0


def test_failed_measurement_is_an_error_and_leaves_the_folder_alone(tmp_path, capsys):
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    code = main(["export-c", str(SCENARIOS / "circle_proposed.toml"), "--out", str(target),
                 "--compiler", "/bin/false"])
    assert code == 2
    assert "measuring wmr.c with /bin/false failed" in capsys.readouterr().err
    assert sorted(p.name for p in target.iterdir()) == ["keep.txt"]
