"""Code generation and build: compiled C against the symbolic graphs, the
cache, and the failures a user can meet (no compiler, compiler error, #error)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from wmrgen.build import BuildError, build_library
from wmrgen.codegen import CodegenError, generate_sources
from wmrgen.compiled import CompiledFunction, load_compiled
from wmrgen.library import library_functions
from wmrgen.parameters import PARAMETER_INDEX, Scenario
from wmrgen.runtime import load_library

#: Compiled C against CasADi's own evaluation of the same graph: both run the
#: same operations in double precision; only libm and operation order differ.
CODEGEN_RTOL = 1e-12
#: Random points per function.
N_POINTS = 5
FUNCTION_NAMES = [f.name() for f in library_functions()]
#: Inputs that must be positive (gains, time constants, steps, geometry).
POSITIVE_INPUTS = {"r", "scale", "L", "dt", "T", "kL", "kD", "ktheta", "k1", "k2", "k3",
                   "cx", "cy", "E"}


def random_parameters(rng) -> np.ndarray:
    """The paper's parameter vector, each entry scaled by a factor in [0.8, 1.2], random flags."""
    p = Scenario().parameter_vector() * rng.uniform(0.8, 1.2, size=len(PARAMETER_INDEX))
    for flag in ("use_bflbc", "compensate"):
        p[PARAMETER_INDEX[flag]] = rng.integers(0, 2)
    p[PARAMETER_INDEX["path_vx"]] = rng.uniform(-1, 1)
    return p


def random_input(name: str, shape, rng, inputs: dict):
    if name == "p":
        return random_parameters(rng)
    if name in ("k", "k0"):
        return float(rng.integers(0, 200))
    if name == "slope":  # the normaliser needs E * slope >= 2
        return 2 / inputs["E"] * rng.uniform(1.0, 3.0)
    if name == "path":
        return Scenario().path.vector() + rng.uniform(-0.2, 0.2, size=7)
    value = rng.uniform(-2, 2, size=shape)
    if name in POSITIVE_INPUTS:
        value = rng.uniform(0.5, 2, size=shape)
    if name == "dt":
        value = rng.uniform(0.001, 0.02, size=shape)
    return value


@pytest.mark.parametrize("name", FUNCTION_NAMES)
def test_compiled_matches_symbolic(library, rng, name):
    compiled, symbolic = library.function(name), library.symbolic(name)
    for _ in range(N_POINTS):
        inputs = {}
        for i in range(symbolic.n_in()):
            inputs[symbolic.name_in(i)] = random_input(symbolic.name_in(i), symbolic.size_in(i),
                                                       rng, inputs)
        expected = symbolic.call(list(inputs.values()))
        got = compiled(*inputs.values())
        for i, (c, s) in enumerate(zip(got, expected)):
            s = np.array(s)
            assert np.all(np.isfinite(s)), f"{name} output {i} not finite at {inputs}"
            scale = max(1.0, float(np.max(np.abs(s))))
            np.testing.assert_allclose(c, s, rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL * scale,
                                       err_msg=f"{name} output {symbolic.name_out(i)}")


def test_casadi_external_loads_every_function(library, rng):
    """The library is also a valid CasADi external: the names we generate are its symbols."""
    for name in ("plant", "control", "step_continuous", "simulate_zoh_10"):
        external = ca.external(name, str(library.build.library))
        symbolic = library.symbolic(name)
        inputs = {}
        for i in range(symbolic.n_in()):
            inputs[symbolic.name_in(i)] = random_input(symbolic.name_in(i), symbolic.size_in(i),
                                                       rng, inputs)
        for e, s in zip(external.call(list(inputs.values())), symbolic.call(list(inputs.values()))):
            np.testing.assert_allclose(np.array(e), np.array(s), rtol=CODEGEN_RTOL,
                                       atol=CODEGEN_RTOL)


def test_second_build_reuses_the_first(tmp_path):
    functions = library_functions()
    first = build_library(functions, root=tmp_path)
    stamp = first.library.stat().st_mtime_ns
    second = build_library(functions, root=tmp_path)
    assert not first.reused and second.reused
    assert second.library == first.library and second.library.stat().st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.key]  # no staging left


def test_flags_and_functions_shape_the_key(tmp_path):
    functions = library_functions()
    base = build_library(functions[:2], root=tmp_path)
    other_flags = build_library(functions[:2], root=tmp_path, flags=("-O2", "-fPIC", "-shared"))
    other_functions = build_library(functions[:3], root=tmp_path)
    assert len({base.key, other_flags.key, other_functions.key}) == 3
    assert not other_flags.reused and not other_functions.reused


def test_compiler_error_is_reported_with_its_output(tmp_path):
    # gcc and clang's own words; neither occurs in the command echoed in the message
    with pytest.raises(BuildError, match="unrecognized command-line option|unknown argument"):
        build_library(library_functions()[:1], root=tmp_path,
                      flags=("-fPIC", "-shared", "-fno-such-option-wmrgen"))
    assert list(tmp_path.iterdir()) == []  # no half-written build left behind


def test_missing_compiler_falls_back_to_the_virtual_machine(tmp_path):
    with pytest.warns(RuntimeWarning, match="no C compiler found.*virtual machine"):
        library = load_library(root=tmp_path, compiler="no-such-compiler-wmrgen")
    assert library.backend == "casadi-vm"
    np.testing.assert_allclose(library.plant([0, 0, 0], [1, 0], 1.0, 0.0), [1, 0, 0])


def test_error_directive_in_generated_code_fails_loudly(tmp_path):
    x = ca.SX.sym("x")
    unsupported = ca.integrator("cvodes_step", "cvodes", {"x": x, "ode": -x}, 0, 1)
    with pytest.raises(CodegenError, match="#error"):
        generate_sources([unsupported], tmp_path)


def test_unknown_function_name_is_a_clear_error(library):
    with pytest.raises(KeyError, match="not in the compiled library"):
        CompiledFunction(load_compiled(library.build.library), "no_such_function")
    with pytest.raises(AttributeError, match="no generated function named 'nope'"):
        library.nope


def test_wrong_input_size_is_a_clear_error(library):
    with pytest.raises(ValueError, match="plant: input 0 needs 3x1 values"):
        library.plant([0, 0], [1, 0], 1.0, 0.0)


def test_compiler_identity_and_generator_shape_the_key():
    from wmrgen.codegen import cache_key

    functions = library_functions()[:2]
    base = cache_key(functions, "cc 12.2 x86_64", ["-O3"])
    assert cache_key(functions, "cc 12.2 x86_64", ["-O3"]) == base  # deterministic
    assert cache_key(functions, "clang 14 x86_64", ["-O3"]) != base
    assert cache_key(functions, "cc 12.2 x86_64", ["-O3"], generator="other") != base
