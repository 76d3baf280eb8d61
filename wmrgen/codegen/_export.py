"""``wmrgen export-c``: the sampled controller and observer as a standalone C99 folder.

For one scenario's structure (its law, compensation, path and slip model, run
as the ``zoh`` controller), CasADi generates the controller sample (the same
graph as the simulator's ``zoh`` mode: reference, errors, law, compensation,
discrete observer update), the parameter check and, for the example, the
held-input RK4 plant step, through the same :func:`generate_sources` as the
library builds. The API (``wmr.h``/``wmr.c``), the example, Makefile, CMake
file and README are rendered from ``templates/``; the parameter struct's
fields, units and ranges come from the parameter specification. Work arrays
are sized at export time: no malloc, no global mutable state, no CasADi
runtime.

The parameter check is one flag per rule (:func:`param_checks`): every field
finite, then each field's range rule, then the constraints between runtime
fields; the C side maps the first failing flag to a distinct return code and
the offending field. A folder is written only when it is new, empty, or
written by export-c before (its marker file lists the files it wrote, and
only those are replaced), unless ``force`` is given.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..errors import ExportError
from .._io import atomic_write, json_text
from ..model import DT, Structure
from ..model import _closed_loop as loop
from ..model._plant import DISTURBANCE_SCALE, disturbance
from ..scenario import Scenario
from ..errors import CompilerNotFound
from ._compiler import find_compiler
from ._generate import generate_sources
from ._templates import render

GENERATED = "wmr_generated"
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion")
#: Largest finite double: the exported check refuses NaN and infinities with it.
DBL_MAX = 1.7976931348623157e308


def export_structure(scenario: Scenario) -> Structure:
    """The scenario's structure run as a sampled controller."""
    return dataclasses.replace(scenario.structure, control="zoh")


def struct_fields(scenario: Scenario) -> list[str]:
    """C names of the exported parameter struct's fields, in the order of q."""
    return [entry.c_name for entry in export_structure(scenario).assemble().entries]


@dataclasses.dataclass(frozen=True)
class Check:
    """One flag of the exported ``wmr_params_valid``: 1 when the rule holds.

    A failure makes ``wmr_params_check`` return ``code`` (a ``WMR_ERR_PARAM_*``
    name of wmr.h) with ``field``, the index of the offending struct field.
    """

    code: str
    field: int
    text: str  # the rule as the README and the C comment show it
    flag: ca.SX


def runtime_constraints(a) -> list:
    """The constraints of assembly ``a`` over runtime keys only (the exported C checks these)."""
    runtime = {p.key for p in a.parameters}
    return [k for k in a.constraints if all(key in runtime for key in k.keys)]


def constraint_field(a, constraint) -> int:
    """The struct field a failed constraint reports: the first field of its ``reported``
    key when that is a runtime key (it may be a structural switch), else of its first key."""
    runtime = {p.key for p in a.parameters}
    key = constraint.reported if constraint.reported in runtime else constraint.keys[0]
    return next(i for i, e in enumerate(a.entries) if e.parameter.key == key)


def param_checks(a, q: ca.SX) -> list[Check]:
    """The checks of the parameter vector ``q`` (length ``len(a.entries)``), in the order
    ``wmr_params_check`` reports them: every field finite, each field's rule, the constraints."""
    prm = a.values(q)
    entries = a.entries
    checks = [Check("WMR_ERR_PARAM_NOT_FINITE", i, f"{e.c_name} finite", ca.fabs(q[i]) <= DBL_MAX)
              for i, e in enumerate(entries)]
    checks += [Check("WMR_ERR_PARAM_RANGE", i, f"{e.c_name} {e.parameter.rule.text}",
                     ca.SX(e.parameter.rule.test(q[i]))) for i, e in enumerate(entries)]
    checks += [Check("WMR_ERR_PARAM_CONSTRAINT", constraint_field(a, k), k.text,
                     ca.SX(k.test(*(prm[key] for key in k.keys)))) for k in runtime_constraints(a)]
    return checks


def export_functions(scenario: Scenario) -> list[ca.Function]:
    """The exported CasADi functions (names are the C symbols, all prefixed wmr_)."""
    a = export_structure(scenario).assemble()
    q = ca.SX.sym("q", len(a.entries))
    prm = a.values(q)
    n_obs = a.observer.n_states
    t, pose, z, u = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("z", n_obs), ca.SX.sym("u", 2)
    dt = prm[DT]
    d_hat = a.observer.estimate(z, pose[0:2], prm, "zoh", dt)
    c = loop.control(a, t, pose, d_hat, prm)
    extra = [s.name for s in a.law.signals]
    scale = prm[DISTURBANCE_SCALE] if a.structure.slip else 0.0
    dense = lambda xs: [ca.densify(x) for x in xs]
    return [
        ca.Function("wmr_controller", [t, pose, z, q],
                    dense([c["u"], a.observer.update(z, pose, c["u"], prm, dt), d_hat, c["e"],
                           *(c["recorded"][n] for n in extra), c["ref"].vector()]),
                    ["t", "pose", "z", "q"], ["u", "z_next", "d_hat", "e", *extra, "ref"]),
        ca.Function("wmr_observer_init", [pose, q],
                    dense([a.observer.initial_state(pose[0:2], prm, "zoh", dt)]), ["pose0", "q"],
                    ["z0"]),
        ca.Function("wmr_observer_update", [z, pose, u, q],
                    dense([a.observer.update(z, pose, u, prm, dt)]), ["z", "pose", "u", "q"],
                    ["z_next"]),
        ca.Function("wmr_reference", [t, q], dense([loop.reference(a.path, t, prm).vector()]),
                    ["t", "q"], ["ref"]),
        ca.Function("wmr_plant_step", [pose, u, q], dense([loop.held_plant_step(a, pose, u, prm)]),
                    ["pose", "u", "q"], ["pose_next"]),
        ca.Function("wmr_disturbance", [pose, u, q], dense([disturbance(pose[2], u, scale)]),
                    ["pose", "u", "q"], ["d"]),
        ca.Function("wmr_params_valid", [q],
                    dense([ca.vertcat(*(check.flag for check in param_checks(a, q)))]), ["q"],
                    ["valid"]),
    ]


def _c_number(value: float) -> str:
    text = repr(float(value))
    return text if ("." in text or "e" in text) else text + ".0"


def _runner(f: ca.Function) -> str:
    """A static C function calling generated ``f`` with stack work arrays; its last
    input, the parameter vector q, is packed from the struct."""
    others = f.n_in() - 1
    copy = (f"    for (i = 0; i < {others}; ++i) arg[i] = in[i];\n" if others
            else "    (void)in;\n")
    return render("runner.c.in", name=f.name(), sz_arg=f.sz_arg(), sz_res=f.sz_res(),
                  sz_iw=max(f.sz_iw(), 1), sz_w=max(f.sz_w(), 1), copy_inputs=copy,
                  q_index=others, n_out=f.n_out())


def _comment(text: str) -> str:
    """Text safe inside a C comment."""
    return text.replace("*/", "* /")


def _check_cases(checks: list[Check]) -> str:
    """The cases of wmr.c's switch from a failed check to its field and code."""
    return "".join(f"    case {i}: *field = {c.field}; return {c.code};  /* {_comment(c.text)} */\n"
                   for i, c in enumerate(checks))


def _finite_results(f: ca.Function) -> str:
    """C condition: every result of ``f`` (the ``res`` array of its call) is finite."""
    return (" &&\n          ".join(f"all_finite(res[{i}], {f.nnz_out(i)})"
                                     for i in range(f.n_out())))


def _signal_expressions(a) -> list[str]:
    """The C expression of each CSV column in main.c, in signal order."""
    fixed = {"t": "t", "x": "pose[0]", "y": "pose[1]", "theta": "pose[2]", "v": "u[0]",
             "w": "u[1]", "x_d": "out.ref[0]", "y_d": "out.ref[1]", "theta_d": "out.ref[2]",
             "v_r": "out.ref[3]", "w_r": "out.ref[4]", "e_D": "out.e[0]", "e_L": "out.e[1]",
             "e_theta": "out.e[2]", "d_x": "d[0]", "d_y": "d[1]", "d_hat_x": "out.d_hat[0]",
             "d_hat_y": "out.d_hat[1]"}
    return [fixed.get(name, f"out.{name}") for name in a.signal_names]


def _rows(expressions: list[str]) -> str:
    """fprintf lines writing the expressions, five to a line."""
    lines = []
    for start in range(0, len(expressions), 5):
        chunk = expressions[start:start + 5]
        last = start + 5 >= len(expressions)
        formats = ",".join(["%.17g"] * len(chunk)) + ("\\n" if last else ",")
        lines.append(f'        fprintf(file, "{formats}", {", ".join(chunk)});\n')
    return "".join(lines)


def _files(scenario: Scenario, functions) -> tuple[dict[str, str], dict]:
    """The text files but the README, and the context the README needs too."""
    a = export_structure(scenario).assemble()
    entries = a.entries
    defaults = a.vector(scenario.__getitem__)
    law_members = "".join(f"    double {s.name};  /* {s.meaning} [{s.unit}] */\n"
                          for s in a.law.signals)
    controller = next(f for f in functions if f.name() == "wmr_controller")
    law_results = "".join(f"    res[{4 + i}] = &next.{s.name};\n"
                          for i, s in enumerate(a.law.signals))
    checks = param_checks(a, ca.SX.sym("q", len(entries)))
    structure = (f"law {a.law.name}{' + NDOB compensation' if a.composite else ''}, path "
                 f"{a.path.name}, slip model {a.structure.disturbance}")
    common = {"scenario": scenario.name, "generated": GENERATED,
              "strict_flags": " ".join(STRICT_FLAGS), "n_observer": a.observer.n_states,
              "dt_field": DT.entries()[0].c_name, "n_params": len(entries)}
    members = "\n".join(f"    double {e.c_name};  /* {e.name} [{e.parameter.unit}]: "
                        f"{e.parameter.meaning}, {e.parameter.equation} */" for e in entries)
    files = {
        "wmr.h": render("wmr.h.in", **common, structure=structure, param_members=members,
                        law_members=law_members),
        "wmr.c": render("wmr.c.in", **common, n_checks=len(checks),
                        check_cases=_check_cases(checks),
                        name_cases="".join(f'    case {i}: return "{e.c_name}";\n'
                                           for i, e in enumerate(entries)),
                        finite_results=_finite_results(controller),
                        pack=", ".join(f"p->{e.c_name}" for e in entries),
                        runners="\n".join(_runner(f) for f in functions),
                        assign="\n".join(f"    p->{e.c_name} = {_c_number(v)};"
                                         for e, v in zip(entries, defaults)),
                        n_results=controller.n_out(), law_results=law_results,
                        ref_result=controller.n_out() - 1),
        "main.c": render("main.c.in", **common, n_steps=scenario.n_steps,
                         pose0=", ".join(_c_number(v) for v in scenario.initial_pose),
                         header=",".join(a.signal_names), rows=_rows(_signal_expressions(a))),
        f"{GENERATED}_unit.c": render("unit.c.in", **common),
        "Makefile": render("Makefile.in", **common),
        "CMakeLists.txt": render("CMakeLists.txt.in", **common),
    }
    return files, common


def _cell(text: str) -> str:
    """Text for a Markdown table cell: a bare | would split it."""
    return text.replace("|", "\\|")


def _readme(scenario: Scenario, measured: dict, common: dict) -> str:
    a = export_structure(scenario).assemble()
    entries = a.entries
    param_table = "\n".join(
        f"| `{e.c_name}` | `{e.name}` | {e.parameter.unit} | {_cell(e.parameter.meaning)} "
        f"({e.parameter.equation}) | {e.parameter.rule.text} |" for e in entries)
    constraints = ", ".join(f"`{k.text}` (reported for `{entries[constraint_field(a, k)].c_name}`)"
                            for k in runtime_constraints(a)) or "none"
    outputs = [("v", "m/s", "forward velocity command, eq (11)"),
               ("w", "rad/s", "angular velocity command, eq (11)"),
               ("d_hat[2]", "m/s", "disturbance estimate (world x, y), eq (8)"),
               ("e[3]", "m, m, rad", "posture error e_D, e_L, e_theta"),
               *((s.name, s.unit, s.meaning) for s in a.law.signals),
               ("ref[5]", "m, m, rad, m/s, rad/s", "x_d, y_d, theta_d, v_r, w_r")]
    if measured:
        stack_rows = "\n".join(f"| `{name}` | {amount} | {kind} |"
                               for name, (amount, kind) in sorted(measured["stack"].items()))
        size_rows = "\n".join(f"| `{obj}` | {s['text']} | {s['data']} | {s['bss']} |"
                              for obj, s in measured["sizes"].items())
        size = render("size.md.in", compiler=measured["compiler"], flags=measured["flags"],
                      chain_bytes=measured["wmr_step_chain_bytes"], stack_rows=stack_rows,
                      size_rows=size_rows)
    else:
        size = "Stack use and code size were not measured: no C compiler or `size` was found.\n"
    return render("README.md.in", **common, description=scenario.description,
                  law=a.law.name, law_description=a.law.description,
                  compensation_text=" with NDOB compensation" if a.composite else "",
                  compensation_row="compensation u = eta - g^-1 C d_hat, eq (11)-(13); "
                  if a.composite else "", path=a.path.name, path_description=a.path.description,
                  columns=", ".join(f"`{n}`" for n in a.signal_names), param_table=param_table,
                  constraints=constraints,
                  output_table="\n".join(f"| `{n}` | {u} | {_cell(m)} |" for n, u, m in outputs),
                  size_section=size)


_BOILERPLATE = re.compile(r"_(checkout|release|incref|decref|n_in|n_out|name_in|name_out|"
                          r"sparsity_in|sparsity_out|default_in|work|work_bytes|"
                          r"casadi_int_size|casadi_real_size)$")


def measure(directory: Path, compiler: str | None = None) -> dict:
    """Stack use (-fstack-usage) and code size (size) of the controller objects."""
    try:
        cc = find_compiler(compiler)
    except CompilerNotFound:
        return {}
    size = shutil.which("size")
    if not size:
        return {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        objects = []
        for source in ("wmr.c", f"{GENERATED}_unit.c"):
            obj = scratch / source.replace(".c", ".o")
            command = [cc, "-O2", "-std=c99", "-fstack-usage", "-c", "-o", str(obj),
                       str(directory / source)]
            result = subprocess.run(command, capture_output=True, text=True, cwd=scratch)
            if result.returncode != 0:
                raise ExportError(f"measuring {source} with {cc} failed:\n"
                                  f"{result.stderr or result.stdout}")
            objects.append(obj)
        stack = {}
        for su in scratch.glob("*.su"):
            for line in su.read_text().splitlines():
                location, amount, kind = line.rsplit("\t", 2)
                stack[location.rsplit(":", 1)[-1]] = (int(amount), kind)
        out = subprocess.run([size, *map(str, objects)], check=True, capture_output=True, text=True)
        rows = [line.split() for line in out.stdout.splitlines()[1:]]
        sizes = {Path(r[5]).name: {"text": int(r[0]), "data": int(r[1]), "bss": int(r[2])}
                 for r in rows}
    stack = {name: v for name, v in stack.items() if not _BOILERPLATE.search(name)}
    frame = lambda *names: sum(stack[n][0] for n in names if n in stack)
    # wmr_step calls the check chain, then the controller chain; the largest generated
    # body is added to the deeper one (the compiler may inline some frames: the sum
    # then over-counts, never under-counts)
    body = max((v[0] for n, v in stack.items() if n.startswith(GENERATED + "_f")), default=0)
    chain = frame("wmr_step") + max(frame("run_wmr_controller", "wmr_controller"),
                                    frame("wmr_params_check", "run_wmr_params_valid",
                                          "wmr_params_valid"),
                                    frame("wmr_params_check", "check_failure"),
                                    frame("all_finite")) + body
    return {"compiler": Path(cc).name, "flags": "-O2 -std=c99", "stack": stack, "sizes": sizes,
            "wmr_step_chain_bytes": chain}


#: The marker file of a folder export-c wrote: the scenario and the files written.
MARKER = ".wmrgen-export"
#: Foreign files named in the error of a refused folder.
SHOWN_FILES = 5


def _plain_name(name) -> bool:
    """A file name of the folder itself (a marker never points elsewhere)."""
    return (isinstance(name, str) and name not in ("", ".", "..")
            and Path(name).name == name and "\\" not in name)


def previous_export(directory: Path) -> list[str] | None:
    """The files an earlier export-c wrote into ``directory`` (from its marker), or None
    when there is no readable marker."""
    try:
        record = json.loads((Path(directory) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    files = record.get("files") if isinstance(record, dict) else None
    if not isinstance(files, list) or not all(_plain_name(n) for n in files):
        return None
    return [name for name in files if name != MARKER]


def _claim(directory: Path, force: bool) -> list[str]:
    """The files of an earlier export in ``directory`` (empty for a new or empty folder);
    raises ExportError for a folder holding files export-c did not write, unless ``force``."""
    if not directory.exists():
        return []
    if not directory.is_dir():
        raise ExportError(f"{directory} exists and is not a folder")
    previous = previous_export(directory)
    if previous is not None:
        return previous
    foreign = sorted(p.name for p in directory.iterdir())
    if foreign and not force:
        listed = ", ".join(foreign[:SHOWN_FILES])
        more = len(foreign) - SHOWN_FILES
        raise ExportError(
            f"{directory} is not empty and was not written by export-c (it holds {listed}"
            f"{f' and {more} more' if more > 0 else ''}); choose a new or empty folder, or "
            "pass --force (force=True) to write into it: files of the export's names are "
            "replaced, the others are left alone")
    return []


def _mark(directory: Path, scenario: Scenario, names) -> None:
    atomic_write(directory / MARKER, json_text({"written_by": "wmrgen export-c",
                                                "scenario": scenario.name,
                                                "files": sorted(names)}))


def export_c(scenario: Scenario, directory: Path, compiler: str | None = None,
             force: bool = False) -> list[Path]:
    """Write the standalone folder for ``scenario`` into ``directory``; return the files.

    ``directory`` must be new, empty or written by export-c before (its marker
    ``.wmrgen-export`` lists the files written; only those are replaced or, when
    this export no longer writes them, removed; files the user added stay). With
    ``force`` a folder holding other files is written into too (same names replaced).
    Raises ExportError otherwise, before anything is generated or written.

    Everything is generated, written and measured in a staging folder first, so a
    failure there leaves ``directory`` as it was; then the marker is written (listing
    the old files and the new, so an interrupted export can be rerun), each file is
    moved in atomically, one after the other, and the marker is rewritten.
    """
    directory = Path(directory)
    previous = _claim(directory, force)
    functions = export_functions(scenario)
    with tempfile.TemporaryDirectory(prefix="wmrgen-export-") as staging:
        staging = Path(staging)
        generate_sources(functions, staging, GENERATED)
        files, common = _files(scenario, functions)
        for name, content in files.items():
            (staging / name).write_text(content)
        (staging / "README.md").write_text(_readme(scenario, measure(staging, compiler), common))
        names = sorted(path.name for path in staging.iterdir())
        directory.mkdir(parents=True, exist_ok=True)
        _mark(directory, scenario, {*names, *previous})
        written = [atomic_write(directory / name, (staging / name).read_bytes()) for name in names]
    for stale in set(previous) - set(names):
        path = directory / stale
        if path.is_file() or path.is_symlink():
            path.unlink()
    _mark(directory, scenario, names)
    return written
