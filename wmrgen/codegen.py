"""C code generation with CasADi's CodeGenerator, and the cache key of a build.

The key is a hash of everything that shapes the compiled library: the
serialized functions, the CasADi version, the code generation options, the
compiler's identity and its flags.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import casadi as ca

SOURCE_NAME = "wmrgen_generated"
#: CodeGenerator options. casadi_int stays at its default (long long): a
#: library built with casadi_int=int crashes casadi.external (CasADi #2616).
CODEGEN_OPTIONS: dict = {"with_header": True, "casadi_real": "double"}


class CodegenError(RuntimeError):
    """CasADi produced C that cannot be compiled (for example an ``#error`` line)."""


def cache_key(functions, compiler_identity: str, flags: list[str], generator: str = "casadi") -> str:
    """Hex digest over the functions, CasADi version, options, generator, compiler and flags."""
    digest = hashlib.sha256()
    header = {"casadi": ca.__version__, "options": CODEGEN_OPTIONS, "generator": generator,
              "compiler": compiler_identity, "flags": flags}
    digest.update(json.dumps(header, sort_keys=True).encode())
    for f in functions:
        digest.update(f.name().encode())
        digest.update(f.serialize().encode())
    return digest.hexdigest()[:16]


def generate_sources(functions, directory: Path) -> tuple[Path, Path]:
    """Write ``wmrgen_generated.c`` and ``.h`` into ``directory``; return their paths.

    Raises CodegenError when CasADi wrote an ``#error`` directive in place of
    code (it reports success anyway, e.g. for some integrator plugins).
    """
    generator = ca.CodeGenerator(SOURCE_NAME + ".c", CODEGEN_OPTIONS)
    for f in functions:
        generator.add(f)
    generator.generate(str(directory) + "/")
    source, header = directory / (SOURCE_NAME + ".c"), directory / (SOURCE_NAME + ".h")
    errors = [line.strip() for line in source.read_text().splitlines()
              if line.lstrip().startswith("#error")]
    if errors:
        raise CodegenError(f"CasADi generated {len(errors)} '#error' line(s) in {source.name}, "
                           f"first: {errors[0]}")
    return source, header
