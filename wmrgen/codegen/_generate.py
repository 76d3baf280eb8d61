"""C code generation with CasADi's CodeGenerator: one call for the library
builds and for ``export-c`` alike, with the ``#error`` scan CasADi needs."""

from __future__ import annotations

import errno
import re
from pathlib import Path

import casadi as ca

from ._templates import render
from ..errors import CodegenError

#: CodeGenerator options. casadi_int stays at its default (long long): a
#: library built with casadi_int=int crashes casadi.external (CasADi #2616).
CODEGEN_OPTIONS: dict = {"with_header": True, "casadi_real": "double"}


def generate_sources(functions, directory: Path, name: str,
                     fast_tanh: bool = True) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` into ``directory``; return their paths.

    Raises CodegenError when CasADi wrote an ``#error`` directive in place of
    code (it reports success anyway, e.g. for some integrator plugins). Its
    tanh calls go to :func:`with_fast_tanh`'s, unless ``fast_tanh`` is False.
    """
    generator = ca.CodeGenerator(name + ".c", CODEGEN_OPTIONS)
    for f in functions:
        generator.add(f)
    generator.generate(str(directory) + "/")
    source, header = directory / (name + ".c"), directory / (name + ".h")
    for path in (source, header):
        written_whole(path)
    text = source.read_text()
    errors = [line.strip() for line in text.splitlines() if line.lstrip().startswith("#error")]
    if errors:
        raise CodegenError(f"CasADi generated {len(errors)} '#error' line(s) in {source.name}, "
                           f"first: {errors[0]}")
    if fast_tanh:
        source.write_text(with_fast_tanh(text))
    return source, header


#: How every file CasADi generates ends (its extern "C" block closed).
CASADI_TRAILER = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'


def written_whole(path: Path) -> None:
    """Raise OSError naming ``path`` unless it ends as CasADi ends every file: CasADi
    reports no error when a write fails (a full disk, a file-size limit) and leaves
    the file cut short."""
    with open(path, "rb") as handle:
        handle.seek(max(0, path.stat().st_size - len(CASADI_TRAILER)))
        if handle.read().decode(errors="replace") != CASADI_TRAILER:
            raise OSError(errno.EIO, "CasADi wrote it cut short (is the disk full?)", str(path))


#: A call of libm's tanh in CasADi's C (not atanh, not a longer name).
_TANH_CALL = re.compile(r"(?<![A-Za-z0-9_])tanh\(")


def with_fast_tanh(text: str) -> str:
    """CasADi's C with its tanh calls going to ``wmrgen_tanh`` (templates/tanh.c.in),
    defined right after ``#include <math.h>``: the slip and the normaliser spend
    16 tanh per RK4 step, the largest cost of the step with glibc's tanh."""
    if not _TANH_CALL.search(text):
        return text
    include = "#include <math.h>\n"
    if include not in text:
        raise CodegenError("CasADi's C does not include <math.h> where wmrgen_tanh would go")
    head, _, rest = text.partition(include)
    return head + include + render("tanh.c.in") + _TANH_CALL.sub("wmrgen_tanh(", rest)
