"""Code generation and build (wmrgen.codegen): compiled C against the symbolic
graphs of several structures, the cache, and the failures a user can meet (no
compiler, compiler error, #error)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from wmrgen.codegen import (BuildError, CodegenError, build_library, ensure_build,
                            generate_sources, load_library)
from wmrgen.codegen._build import cache_key
from wmrgen.codegen._compiled import CompiledFunction, load_compiled
from wmrgen.model import Structure, library_functions
from wmrgen.scenario import Scenario
from wmrgen.codegen._simulate_loop import rule_data
from tiers import slow

#: Compiled C against CasADi's own evaluation of the same graph: both run the
#: same operations in double precision; only libm and operation order differ.
CODEGEN_RTOL = 1e-12
#: Random points per function.
N_POINTS = 5
#: Structures whose whole library is checked: the paper's default, the
#: conventional law without compensation, a sampled no-slip loop, the straight
#: line, and the sampled proposed controller. Each is its own graph and build.
STRUCTURES = (
    Structure(),
    Structure(law="bc", compensate=False),
    Structure(law="bc", compensate=False, control="zoh", disturbance="none"),
    Structure(path="line"),
    Structure(control="zoh"),
)
#: Inputs of the generated functions that must be positive (geometry, gains, steps).
POSITIVE_INPUTS = {"r", "scale", "L", "dt", "E", "weight"}
#: What the default structure's library holds, in order (blocks, then the loop).
DEFAULT_NAMES = ["plant", "disturbance", "plant_jacobian", "posture_error", "normaliser",
                 "compensation", "ndob_rate", "ndob_discrete", "lyapunov", "reference", "control",
                 "closed_loop", "closed_loop_jacobian", "step", "initial_state", "timed_at",
                 "derived", "step_core"]


def _default_scenario(structure: Structure) -> Scenario:
    return Scenario(values=structure.as_dict())


def random_parameters(structure: Structure, rng) -> np.ndarray:
    """The structure's default runtime vector, each entry scaled by a factor in [0.8, 1.2];
    an entry whose default is 0 (the line's path.velocity[1]) is drawn in [-1, 1]."""
    p = _default_scenario(structure).parameter_vector()
    p = p * rng.uniform(0.8, 1.2, size=p.shape)
    zero = p == 0
    p[zero] = rng.uniform(-1, 1, size=int(zero.sum()))
    return p


def random_input(structure: Structure, name: str, shape, rng, inputs: dict):
    if name == "p":
        return random_parameters(structure, rng)
    if name in ("k", "k0"):
        return float(rng.integers(0, 200))
    if name == "slope":  # the normaliser needs E * slope >= 2
        return 2 / inputs["E"] * rng.uniform(1.0, 3.0)
    value = rng.uniform(-2, 2, size=shape)
    if name in POSITIVE_INPUTS:
        value = rng.uniform(0.5, 2, size=shape)
    if name == "dt":
        value = rng.uniform(0.001, 0.02, size=shape)
    return value


def random_inputs(structure: Structure, symbolic: ca.Function, rng) -> list:
    inputs = {}
    for i in range(symbolic.n_in()):
        inputs[symbolic.name_in(i)] = random_input(structure, symbolic.name_in(i),
                                                   symbolic.size_in(i), rng, inputs)
    return list(inputs.values())


@pytest.fixture(scope="module")
def libraries():
    """Compiled library of each structure (built into the default root, reused after)."""
    built = {s: load_library(s) for s in STRUCTURES}
    assert all(lib.backend == "compiled" for lib in built.values()), "needs a C compiler"
    return built


def test_default_library_holds_every_named_function(library):
    assert library.structure == Structure()
    assert library.names == DEFAULT_NAMES


@pytest.mark.parametrize("structure, name", [
    pytest.param(s, f.name(), id=f"{s.label}-{f.name()}")
    for s in STRUCTURES for f in library_functions(s)])
def test_compiled_matches_symbolic(libraries, rng, structure, name):
    library = libraries[structure]
    compiled, symbolic = library.function(name), library.symbolic(name)
    for _ in range(N_POINTS):
        inputs = random_inputs(structure, symbolic, rng)
        expected = symbolic.call(inputs)
        got = compiled(*inputs)
        assert len(got) == len(expected) == symbolic.n_out()
        for i, (c, s) in enumerate(zip(got, expected)):
            s = np.array(s)
            assert np.all(np.isfinite(s)), f"{name} output {i} not finite at {inputs}"
            scale = max(1.0, float(np.max(np.abs(s), initial=0.0)))  # zoh's R is empty
            np.testing.assert_allclose(c, s, rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL * scale,
                                       err_msg=f"{structure.label} {name} output "
                                               f"{symbolic.name_out(i)}")


@pytest.mark.parametrize("structure", STRUCTURES[:3], ids=lambda s: s.label)
@pytest.mark.parametrize("name", ["plant", "control", "step", "step_core"])
def test_casadi_external_loads_the_library(libraries, rng, structure, name):
    """The library is also a valid CasADi external: the names we generate are its symbols."""
    library = libraries[structure]
    external = ca.external(name, str(library.build.library))
    symbolic = library.symbolic(name)
    inputs = random_inputs(structure, symbolic, rng)
    for e, s in zip(external.call(inputs), symbolic.call(inputs), strict=True):
        np.testing.assert_allclose(np.array(e), np.array(s), rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL)


def test_a_law_that_is_not_chosen_is_not_in_the_graph(libraries):
    # the conventional law's control has no e_D_norm output and no gains.kD in its p
    bc = libraries[Structure(law="bc", compensate=False)]
    default = libraries[Structure()]
    assert [bc.symbolic("control").name_out(i) for i in range(bc.symbolic("control").n_out())] \
        == ["u", "e"]
    assert default.symbolic("control").name_out(2) == "e_D_norm"
    assert bc.symbolic("step").size1_in(2) == len(Structure(law="bc", compensate=False)
                                                  .assemble().entries)


# --- the cache ----------------------------------------------------------------------

@slow  # a build of its own; test_cache checks reuse on a copied build
def test_second_build_reuses_the_first(tmp_path):
    functions = library_functions(Structure())
    data = rule_data(Structure().assemble().signal_names)  # what the run's reducer reads
    first = build_library(functions, root=tmp_path, data=data)
    stamp = first.library.stat().st_mtime_ns
    second = build_library(functions, root=tmp_path, data=data)
    assert not first.reused and second.reused
    assert second.library == first.library and second.library.stat().st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.iterdir()) == [first.key]  # no staging left


def test_flags_and_functions_shape_the_key(tmp_path):
    functions = library_functions(Structure())
    base = build_library(functions[:2], root=tmp_path)
    other_flags = build_library(functions[:2], root=tmp_path, flags=("-O2", "-fPIC", "-shared"))
    other_functions = build_library(functions[:3], root=tmp_path)
    assert len({base.key, other_flags.key, other_functions.key}) == 3
    assert not other_flags.reused and not other_functions.reused


def test_each_structure_builds_its_own_library(libraries):
    keys = {s: lib.build.key for s, lib in libraries.items()}
    assert len(set(keys.values())) == len(STRUCTURES)
    directories = {lib.build.directory for lib in libraries.values()}
    assert len(directories) == len(STRUCTURES)


@pytest.mark.parametrize("values", [
    {"gains.kD": 5.0, "gains.T": 0.5},
    {"observer.C[1]": 0.25, "robot.r": 2.0, "disturbance.scale": 0.0},
    {"path.radius": 3.0, "time.dt": 0.02, "robot.initial_pose[0]": 1.0},
], ids=["gains", "observer-robot", "path-time-pose"])
def test_numbers_of_the_same_structure_never_rebuild(library, values):
    scenario = Scenario().with_values(values)
    assert scenario.structure == Structure() and scenario != Scenario()
    assert load_library(scenario) is library
    again = ensure_build(scenario.structure)
    assert again.reused and again.key == library.build.key


def test_compiler_identity_flags_and_generator_shape_the_key():
    functions = library_functions(Structure())[:2]
    base = cache_key(functions, "cc 12.2 x86_64", ["-O3"], "casadi-codegen")
    same = cache_key(functions, "cc 12.2 x86_64", ["-O3"], "casadi-codegen")
    assert same == base  # deterministic
    assert cache_key(functions, "clang 14 x86_64", ["-O3"], "casadi-codegen") != base
    assert cache_key(functions, "cc 12.2 x86_64", ["-O2"], "casadi-codegen") != base
    assert cache_key(functions, "cc 12.2 x86_64", ["-O3"], "other") != base


def test_a_different_structure_gives_a_different_key():
    key = lambda functions: cache_key(functions, "cc", ["-O3"], "casadi-codegen")
    assert len({key(library_functions(s)) for s in STRUCTURES}) == len(STRUCTURES)
    cached = library_functions(Structure())
    rebuilt = library_functions.__wrapped__(Structure())  # past the lru_cache: new graphs
    assert all(a is not b for a, b in zip(rebuilt, cached))
    assert key(rebuilt) == key(cached)  # the graph is rebuilt identically


# --- failures -------------------------------------------------------------------------

def test_compiler_error_is_reported_with_its_output(tmp_path):
    # gcc and clang's own words; neither occurs in the command echoed in the message
    with pytest.raises(BuildError, match="unrecognized command-line option|unknown argument"):
        build_library(library_functions(Structure())[:1], root=tmp_path,
                      flags=("-fPIC", "-shared", "-fno-such-option-wmrgen"))
    assert list(tmp_path.iterdir()) == []  # no half-written build left behind


def test_missing_compiler_falls_back_to_the_virtual_machine(tmp_path):
    with pytest.warns(RuntimeWarning, match="no C compiler found.*virtual machine"):
        library = load_library(root=tmp_path, compiler="no-such-compiler-wmrgen")
    assert library.backend == "casadi-vm" and library.build is None
    np.testing.assert_allclose(library.plant([0, 0, 0], [1, 0], 1.0, 0.0), [1, 0, 0])
    assert list(tmp_path.iterdir()) == []


def test_error_directive_in_generated_code_fails_loudly(tmp_path):
    x = ca.SX.sym("x")
    unsupported = ca.integrator("cvodes_step", "cvodes", {"x": x, "ode": -x}, 0, 1)
    with pytest.raises(CodegenError, match="#error"):
        generate_sources([unsupported], tmp_path, "unsupported")


def test_unknown_function_name_is_a_clear_error(library):
    with pytest.raises(KeyError, match="not in the compiled library"):
        CompiledFunction(load_compiled(library.build.library), "no_such_function")
    with pytest.raises(AttributeError, match="no generated function named 'nope'"):
        library.nope


def test_function_names_no_longer_carry_the_mode(libraries):
    # changed on purpose: one structure, one mode, so `step`, not `step_continuous`
    with pytest.raises(KeyError, match="no generated function named 'step_continuous'"):
        libraries[Structure()].function("step_continuous")


def test_wrong_input_size_is_a_clear_error(library):
    # changed on purpose: inputs are named by the CasADi Function's name_in, not by index
    with pytest.raises(ValueError, match="plant: input 's' needs 3x1 values"):
        library.plant([0, 0], [1, 0], 1.0, 0.0)
