"""``wmrgen export-c``: the sampled controller and observer as a standalone C99 folder.

For one scenario's law, compensation choice and path family, CasADi generates
the controller sample (the same graph as the simulator's ``zoh`` mode: fuzzy
normaliser, law, compensation, reference, discrete observer update) and, for
the example, the held-input RK4 plant step. A small API (``wmr.h``/``wmr.c``,
written from templates here) wraps them with a parameter struct whose
defaults are the scenario's numbers, an observer state struct, ``wmr_init``
and ``wmr_step``. Work arrays are sized at export time: no malloc, no global
mutable state, no CasADi runtime.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from . import closed_loop, observer
from .export_templates import (CMAKELISTS, GENERATED, MAKEFILE, STRICT_FLAGS, UNIT, api_header,
                               api_source, example_main, readme, struct_fields)
from .normaliser import normalise
from .parameters import PARAMETER_NAMES, Scenario
from .plant import disturbance
from .reference import reference

__all__ = ["ExportError", "STRICT_FLAGS", "export_c", "export_functions", "measure", "struct_fields"]


class ExportError(RuntimeError):
    """The export cannot be written (bad scenario, unwritable folder)."""


def _parameters(scenario: Scenario):
    """(q symbols, full parameter dict) with the structural entries as constants."""
    names = struct_fields(scenario)
    q = ca.SX.sym("q", len(names))
    defaults = dict(zip(PARAMETER_NAMES, scenario.parameter_vector()))
    values = {name: q[names.index(name)] if name in names else float(defaults[name])
              for name in PARAMETER_NAMES}
    return q, values


def export_functions(scenario: Scenario) -> list[ca.Function]:
    """The exported CasADi functions (names are the C symbols, all prefixed wmr_)."""
    q, prm = _parameters(scenario)
    t, pose, z = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("z", 2)
    u, e = ca.SX.sym("u", 2), ca.SX.sym("e")
    beta = observer.discrete_gains(prm["L"], prm["dt"])[1]
    d_hat = observer.estimate(z, pose[0:2], beta)
    c = closed_loop.control(t, pose, d_hat, prm)
    z_next = closed_loop.sampled_observer_update(z, pose, c["u"], prm)
    t_ref = ca.SX.sym("t_ref")
    path = ca.vertcat(*(prm[n] for n in PARAMETER_NAMES if n.startswith("path_")))
    return [
        ca.Function("wmr_controller", [t, pose, z, q],
                    [c["u"], z_next, d_hat, c["e"], c["e_D_norm"], c["ref"]],
                    ["t", "pose", "z", "q"], ["u", "z_next", "d_hat", "e", "e_D_norm", "ref"]),
        ca.Function("wmr_observer_init", [pose, q], [-beta * pose[0:2]], ["pose0", "q"], ["z0"]),
        ca.Function("wmr_observer_update", [z, pose, u, q],
                    [closed_loop.sampled_observer_update(z, pose, u, prm)],
                    ["z", "pose", "u", "q"], ["z_next"]),
        ca.Function("wmr_normaliser", [e, q], [normalise(e, prm["E"], prm["slope"])], ["e", "q"], ["n"]),
        ca.Function("wmr_reference", [t_ref, q], [reference(t_ref, path)], ["t", "q"], ["ref"]),
        ca.Function("wmr_plant_step", [pose, u, q], [closed_loop.held_plant_step(pose, u, prm)],
                    ["pose", "u", "q"], ["pose_next"]),
        ca.Function("wmr_disturbance", [pose, u, q],
                    [disturbance(pose[2], u, prm["disturbance_scale"])], ["pose", "u", "q"], ["d"]),
    ]


def measure(directory: Path, compiler: str | None = None) -> dict:
    """Stack use (-fstack-usage) and code size (size) of the controller objects."""
    cc = compiler or shutil.which("cc") or shutil.which("gcc")
    size = shutil.which("size")
    if not cc or not size:
        return {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        objects = []
        for source in ("wmr.c", f"{GENERATED}_unit.c"):
            obj = scratch / source.replace(".c", ".o")
            command = [cc, "-O2", "-std=c99", "-fstack-usage", "-c", "-o", str(obj), str(directory / source)]
            result = subprocess.run(command, capture_output=True, text=True, cwd=scratch)
            if result.returncode != 0:
                raise ExportError(f"measuring {source} with {cc} failed:\n{result.stderr or result.stdout}")
            objects.append(obj)
        stack = {}
        for su in scratch.glob("*.su"):
            for line in su.read_text().splitlines():
                location, amount, kind = line.rsplit("\t", 2)
                stack[location.rsplit(":", 1)[-1]] = (int(amount), kind)
        out = subprocess.run([size, *map(str, objects)], check=True, capture_output=True, text=True)
        rows = [line.split() for line in out.stdout.splitlines()[1:]]
        sizes = {Path(r[5]).name: {"text": int(r[0]), "data": int(r[1]), "bss": int(r[2])} for r in rows}
    boilerplate = re.compile(r"_(checkout|release|incref|decref|n_in|n_out|name_in|name_out|"
                             r"sparsity_in|sparsity_out|default_in|work|work_bytes|"
                             r"casadi_int_size|casadi_real_size)$")
    stack = {name: v for name, v in stack.items() if not boilerplate.search(name)}
    # wmr_step -> run_wmr_controller -> wmr_controller -> its static body (worst case:
    # the compiler may inline some of these, then the sum over-counts)
    chain = [name for name in stack if name in ("wmr_step", "run_wmr_controller", "wmr_controller")
             or (name.startswith(GENERATED + "_f"))]
    controller_body = max((stack[n][0] for n in chain if n.startswith(GENERATED + "_f")), default=0)
    step_chain = sum(stack[n][0] for n in ("wmr_step", "run_wmr_controller", "wmr_controller")
                     if n in stack) + controller_body
    return {"compiler": Path(cc).name, "flags": "-O2 -std=c99", "stack": stack, "sizes": sizes,
            "wmr_step_chain_bytes": step_chain}


def export_c(scenario: Scenario, directory: Path, compiler: str | None = None) -> list[Path]:
    """Write the standalone folder for ``scenario`` into ``directory``.

    Everything is written and measured in a staging folder first and moved in
    file by file at the end, so a failure leaves ``directory`` as it was.
    """
    if scenario.controller.ndob and scenario.robot.r == 0:
        raise ExportError("the composite law needs r != 0")  # check_runnable says so too
    functions = export_functions(scenario)
    with tempfile.TemporaryDirectory(prefix="wmrgen-export-") as staging:
        staging = Path(staging)
        generator = ca.CodeGenerator(GENERATED + ".c", {"with_header": True, "casadi_real": "double"})
        for f in functions:
            generator.add(f)
        generator.generate(str(staging) + "/")
        if "#error" in (staging / (GENERATED + ".c")).read_text():
            raise ExportError(f"CasADi wrote an #error directive into {GENERATED}.c")
        files = {"wmr.h": api_header(scenario), "wmr.c": api_source(scenario, functions),
                 "main.c": example_main(scenario), f"{GENERATED}_unit.c": UNIT,
                 "Makefile": MAKEFILE, "CMakeLists.txt": CMAKELISTS}
        for name, content in files.items():
            (staging / name).write_text(content)
        (staging / "README.md").write_text(readme(scenario, measure(staging, compiler)))
        directory.mkdir(parents=True, exist_ok=True)
        for path in sorted(staging.iterdir()):
            shutil.copyfile(path, directory / path.name)
    return sorted(directory / name for name in os.listdir(directory))
