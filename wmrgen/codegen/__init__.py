"""Code generation: the functions of a structure as C (CasADi's CodeGenerator,
or the SIMD batch emitter), compiled and cached by content hash, loaded and
called through ctypes; and the standalone C export."""

from ..errors import BuildError, CodegenError, CompilerNotFound
from ._build import Build, build_library
from ._compiler import find_compiler
from ._generate import generate_sources
from ._library import BACKENDS, Library, ensure_build, load_library, structure_of
from ._walk import OP_NAMES, Instruction, evaluate, instructions

__all__ = ["BACKENDS", "Build", "BuildError", "CodegenError", "CompilerNotFound", "Instruction",
           "Library", "OP_NAMES", "build_library", "ensure_build", "evaluate", "find_compiler",
           "generate_sources", "instructions", "load_library", "structure_of"]
