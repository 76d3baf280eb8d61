"""C code generation with CasADi's CodeGenerator: one call for the library
builds and for ``export-c`` alike, with the ``#error`` scan CasADi needs."""

from __future__ import annotations

from pathlib import Path

import casadi as ca

#: CodeGenerator options. casadi_int stays at its default (long long): a
#: library built with casadi_int=int crashes casadi.external (CasADi #2616).
CODEGEN_OPTIONS: dict = {"with_header": True, "casadi_real": "double"}


class CodegenError(RuntimeError):
    """CasADi produced C that cannot be compiled (for example an ``#error`` line)."""


def generate_sources(functions, directory: Path, name: str) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` into ``directory``; return their paths.

    Raises CodegenError when CasADi wrote an ``#error`` directive in place of
    code (it reports success anyway, e.g. for some integrator plugins).
    """
    generator = ca.CodeGenerator(name + ".c", CODEGEN_OPTIONS)
    for f in functions:
        generator.add(f)
    generator.generate(str(directory) + "/")
    source, header = directory / (name + ".c"), directory / (name + ".h")
    errors = [line.strip() for line in source.read_text().splitlines()
              if line.lstrip().startswith("#error")]
    if errors:
        raise CodegenError(f"CasADi generated {len(errors)} '#error' line(s) in {source.name}, "
                           f"first: {errors[0]}")
    return source, header
