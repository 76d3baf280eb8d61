"""``wmrgen export-c``: the sampled controller and observer as a standalone C99 folder.

For one scenario's structure (its law, compensation, path and slip model, run
as the ``zoh`` controller), CasADi generates the controller sample (the same
graph as the simulator's ``zoh`` mode: reference, errors, law, compensation,
discrete observer update), the parameter check and, for the example, the
held-input RK4 plant step, through the same :func:`generate_sources` as the
library builds. The API (``wmr.h``/``wmr.c``), the example, Makefile, CMake
file and README are rendered from ``templates/``, every one from the one
export plan (:mod:`._plan`): the parameter struct's fields, units and ranges
come from the parameter specification, the outputs and the CSV columns from
the signal declarations. Work arrays are sized at export time: no malloc, no
global mutable state, no CasADi runtime. Where the folder may be written is
:mod:`._export_folder`'s rule.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import casadi as ca

from .._io import naming, replace_directory, staging_directory, write_text
from ..model import DT
from ..scenario import Scenario
from ..spec import SOURCES, elements
from ._export_folder import MARKER, carry_over, claim, mark
from ._generate import generate_sources
from ._measure import measure
from ..model._plant import R
from ._plan import (GENERATED, POSES, REFERENCES, SPLIT, Export, constraint_field, controller_state_size,
                    export_plan,
                    runtime_constraints)
from ._templates import c_double, render

__all__ = ["STRICT_FLAGS", "export_c", "write_export"]

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion")


def _comment(text: str) -> str:
    """Text safe inside a C comment."""
    return text.replace("*/", "* /")


def _cell(text: str) -> str:
    """Text for a Markdown table cell: a bare | would split it."""
    return text.replace("|", "\\|")


def _runner(f: ca.Function) -> dict:
    """What wmr.c's runner of generated ``f`` is sized by (its work arrays, on the
    stack; its last input is the parameter vector q)."""
    return {"name": f.name(), "sz_arg": f.sz_arg(), "sz_res": f.sz_res(),
            "sz_iw": max(f.sz_iw(), 1), "sz_w": max(f.sz_w(), 1), "q_index": f.n_in() - 1,
            "n_out": f.n_out()}


def _results(plan: Export, controller: ca.Function) -> list[dict]:
    """Where wmr_step lets wmr_controller write each result (the temporaries of the
    control and the observer state, else the member of the output being made) and
    how many values it has (all checked finite)."""
    members = {m.name: m for m in plan.members}
    targets = []
    for i, name in enumerate(controller.name_out()):
        member = members.get(name)
        target = name if member is None else f"next.{name}" if member.array else f"&next.{name}"
        targets.append({"index": i, "target": target, "nnz": controller.nnz_out(i)})
    return targets


def _member_comment(member) -> str:
    if not member.array:
        (s,) = member.signals
        return _comment(f"{s.meaning} [{s.unit}]")
    parts = ", ".join(f"{s.name} [{s.unit}]" for s in member.signals)
    return _comment(f"{SOURCES[member.name]}: {parts}")


def context(plan: Export) -> dict:
    """What every template of the export is rendered from (the FMU's too)."""
    a, entries = plan.assembly, plan.entries
    structure = (f"law {a.law.name}{' + NDOB compensation' if a.composite else ''}, path "
                 f"{a.path.name}, slip model {a.structure.disturbance}")
    params = [{"index": i, "c_name": e.c_name, "name": e.name, "unit": e.parameter.unit,
               "meaning": _cell(e.parameter.meaning), "equation": e.parameter.equation,
               "rule": e.parameter.rule.text, "value": c_double(v),
               "comment": _comment(f"{e.name} [{e.parameter.unit}]: {e.parameter.meaning}, "
                                   f"{e.parameter.equation}")}
              for i, (e, v) in enumerate(zip(entries, plan.defaults))]
    members = [{"declarator": m.declarator, "comment": _member_comment(m),
                "units": ", ".join(s.unit for s in m.signals),
                "meaning": _cell(m.signals[0].meaning if not m.array else "; ".join(
                    f"{s.name}: {s.meaning}" for s in m.signals))} for m in plan.members]
    split = [{"name": s.name, "index": s.index} for source in SPLIT
             for s in elements(plan.signals, source)]
    return {"scenario": plan.scenario.name, "generated": GENERATED, "structure": structure,
            "strict_flags": " ".join(STRICT_FLAGS), "n_observer": controller_state_size(a),
            "n_observer_own": a.observer.n_states,
            "pose_text": POSES[plan.pose], "axle": int(plan.pose == "axle"),
            "reference_text": REFERENCES[plan.reference],
            "external": [{}] if plan.reference == "external" else [],
            "ref_param": "const double ref[6], " if plan.reference == "external" else "",
            "ref_arg": "ref, " if plan.reference == "external" else "",
            "ref_check": (" || ref == 0 || !all_finite(ref, 6)" if plan.reference == "external"
                          else ""),
            "axle_pose": [{}] if plan.pose == "axle" else [],
            "c_pose": [] if plan.pose == "axle" else [{}],
            "r_field": R.entries()[0].c_name,
            "observer_input": f'"{a.structure.observer_input}"',
            "dt_field": DT.entries()[0].c_name, "n_params": len(entries), "params": params,
            "members": members, "n_ref": len(elements(a.signals, "ref")),
            "ref_names": ", ".join(s.name for s in elements(a.signals, "ref")),
            "split": split, "n_u": len(elements(a.signals, "u")),
            "law_states": ", ".join(s.name for s in a.controller_states) or "none",
            "plant": a.plant.name, "n_plant_states": len(a.plant.states),
            "plant_states": ", ".join(s.name for s in a.plant.states) or "none",
            "n_plant_signals": len(a.plant.signals),
            "plant_signal_names": ", ".join(s.name for s in a.plant.signals) or "none",
            "plant_states_size": max(1, len(a.plant.states)),
            "plant_signals_size": max(1, len(a.plant.signals))}


def _main_step(plan: Export) -> dict:
    """main.c's call of the controller: wmr_step, or wmr_step_achieved fed the example
    plant's mean velocity over the last sample (observer.input = "achieved"); with an
    external reference, the scenario's path sampled from outside as ``ref``."""
    ref = "ref, " if plan.reference == "external" else ""
    if plan.assembly.structure.observer_input != "achieved":
        return {"step_call": f"wmr_step(&obs, &p, t, reading, {ref}&out)",
                "step_name": "wmr_step", "encoders": []}
    return {"step_call": "wmr_step_achieved(&obs, &p, t, reading, k > 0 ? pose_prev : 0, "
                         f"k > 0 ? u_mean : 0, {ref}&out)",
            "step_name": "wmr_step_achieved", "encoders": [{}]}


def _files(plan: Export, common: dict) -> dict[str, str]:
    """The text files but the README; ``common`` is the plan's :func:`context`."""
    controller = plan.function("wmr_controller")
    return {
        "wmr.h": render("wmr.h.in", **common),
        "wmr.c": render("wmr.c.in", **common, n_checks=len(plan.checks),
                        checks=[{"index": i, "field": k.field, "code": k.code,
                                 "text": _comment(k.text)} for i, k in enumerate(plan.checks)],
                        runners=[_runner(f) for f in plan.functions],
                        n_results=controller.n_out(), results=_results(plan, controller)),
        "main.c": render("main.c.in", **common, n_steps=plan.scenario.n_steps,
                         **_main_step(plan),
                         pose0=", ".join(c_double(v) for v in plan.scenario.initial_pose),
                         header=",".join(s.name for s in plan.signals),
                         n_columns=len(plan.signals),
                         columns=[{"index": i, "value": plan.c_value(s, "out", "pose")}
                                  for i, s in enumerate(plan.signals)]),
        f"{GENERATED}_unit.c": render("unit.c.in", **common),
        "Makefile": render("Makefile.in", **common),
        "CMakeLists.txt": render("CMakeLists.txt.in", **common),
    }


def _readme(plan: Export, common: dict, measured: dict) -> str:
    a, scenario = plan.assembly, plan.scenario
    reported = lambda k: plan.entries[constraint_field(a, k)].c_name
    constraints = ", ".join(f"`{k.text}` (reported for `{reported(k)}`)"
                            for k in runtime_constraints(a)) or "none"
    if measured:
        size = render("size.md.in", compiler=measured["compiler"], flags=measured["flags"],
                      chain_bytes=measured["wmr_step_chain_bytes"],
                      stack=[{"name": name, "bytes": amount, "kind": kind}
                             for name, (amount, kind) in sorted(measured["stack"].items())],
                      sizes=[{"object": obj, **s} for obj, s in measured["sizes"].items()])
    else:
        size = "Stack use and code size were not measured: no C compiler or `size` was found.\n"
    return render("README.md.in", **common, description=scenario.description,
                  law=a.law.name, law_description=a.law.description,
                  compensation_text=" with NDOB compensation" if a.composite else "",
                  compensation_row="compensation u = eta - g^-1 C d_hat, eq (11)-(13); "
                  if a.composite else "", path=a.path.name, path_description=a.path.description,
                  columns=", ".join(f"`{s.name}`" for s in plan.signals),
                  constraints=constraints, size_section=size)


def write_export(plan: Export, directory: Path, compiler: str | None = None,
                 measured: bool = True) -> list[Path]:
    """Write the folder of ``plan`` into ``directory`` (a new or empty folder, or one
    export-c wrote: see :func:`export_c`); return the files. ``measured=False`` skips
    the stack and size measurement (the README then says so)."""
    directory = Path(directory)
    previous = claim(directory, force=False)
    return _write(plan, directory, previous, compiler, measured)


def _write(plan: Export, directory: Path, previous: list[str], compiler: str | None,
           measured: bool) -> list[Path]:
    with naming(directory):
        staging = staging_directory(directory.resolve())
    try:
        with naming(directory, staging):  # a full disk: the folder is as it was
            generate_sources(plan.functions, staging, GENERATED)
            common = context(plan)
            for name, content in _files(plan, common).items():
                write_text(staging / name, content)
            sizes = measure(staging, compiler) if measured else {}
            write_text(staging / "README.md", _readme(plan, common, sizes))
            names = sorted(path.name for path in staging.iterdir())
            mark(staging, plan.scenario.name, names)
            carry_over(directory, staging, {*names, *previous, MARKER})
            replace_directory(staging, directory.resolve())
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [directory / name for name in names]


def export_c(scenario: Scenario, directory: Path, compiler: str | None = None,
             force: bool = False, pose: str = "c", reference: str = "path") -> list[Path]:
    """Write the standalone folder for ``scenario`` into ``directory``; return the files.
    ``pose``: the point whose pose the controller reads, ``"c"`` or ``"axle"``
    (:data:`~._plan.POSES`).

    ``directory`` must be new, empty or written by export-c before (its marker
    ``.wmrgen-export`` lists the files written; only those are replaced or, when
    this export no longer writes them, removed; files the user added stay). With
    ``force`` a folder holding other files is written into too (same names replaced).
    Raises ExportError otherwise, before anything is generated or written.

    The whole new folder (the export, its marker and the files of ``directory`` that
    are not the earlier export's) is made in a staging folder beside it and swapped
    in with one rename (:func:`~wmrgen._io.replace_directory`): a failure (a full
    disk) or a kill at any moment leaves ``directory`` as it was, never a mixture of
    two exports.
    """
    directory = Path(directory)
    plan = export_plan(scenario, pose, reference)
    previous = claim(directory, force)
    return _write(plan, directory, previous, compiler, True)
