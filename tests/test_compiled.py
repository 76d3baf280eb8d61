"""The strict Python API of the generated functions (wmrgen.codegen._compiled and the
``Library`` attribute wrapper): wrong counts, non-numbers and unsafe output buffers are
refused with a message naming the function and the argument, before any C runs; valid
calls, converted inputs and non-finite inputs still compute."""

from __future__ import annotations

import inspect
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction

import numpy as np
import pytest

from wmrgen.codegen._compiled import CompiledFunction, VirtualFunction, load_compiled

#: Compiled C against CasADi's own evaluation of the same graph (see test_codegen).
CODEGEN_RTOL = 1e-12
#: A valid call of plant: pose s (3), wheel speeds u (2), r and the slip scale.
PLANT_INPUTS = ([0.1, -0.2, 0.3], [1.0, 0.5], 1.0, 0.5)
#: plant_jacobian has two outputs, A (3x3) and B (3x2): for None and matrix buffers.
JACOBIAN = "plant_jacobian"
#: Calls spread over four threads in the thread test.
N_THREAD_CALLS = 400


@pytest.fixture(params=["compiled", "casadi-vm"])
def backend(request, library, vm_library):
    """The default structure's library on each backend."""
    return library if request.param == "compiled" else vm_library


class Untouchable(Exception):
    """Raised by a guarded function when its evaluation is reached."""


def _fresh(backend, name):
    """A new instance of ``name`` (not the library's own) on ``backend``."""
    if backend.backend == "compiled":
        return CompiledFunction(load_compiled(backend.build.library), name)
    return VirtualFunction(backend.symbolic(name))


@pytest.fixture
def guarded(backend):
    """Factory: a fresh instance of a function whose evaluation raises Untouchable, so a
    test can tell a refusal before the call from a failure in it."""
    def make(name):
        function = _fresh(backend, name)
        def reached(*args):
            raise Untouchable(name)
        if isinstance(function, CompiledFunction):
            function._fn = reached  # the ctypes entry point
        else:
            function._evaluate = reached
        return function
    return make


def _expected(backend, name, inputs):
    return [np.array(r) for r in backend.symbolic(name).call(list(inputs))]


# --- counts -------------------------------------------------------------------------

@pytest.mark.parametrize("inputs", [PLANT_INPUTS[:3], PLANT_INPUTS + (1.0,)], ids=["3", "5"])
def test_wrong_number_of_inputs_names_the_function_and_the_counts(backend, inputs):
    pattern = rf"plant takes 4 inputs \(s, u, r, scale\), got {len(inputs)}"
    with pytest.raises(TypeError, match=pattern):
        backend.function("plant")(*inputs)
    with pytest.raises(TypeError, match=pattern):
        backend.function("plant").call_into(inputs, [np.empty((3, 1))])
    with pytest.raises(TypeError, match=pattern):
        backend.plant(*inputs)


@pytest.mark.parametrize("n_buffers", [1, 3])
def test_wrong_number_of_output_buffers_is_refused(guarded, n_buffers):
    function = guarded(JACOBIAN)
    with pytest.raises(TypeError, match=rf"plant_jacobian has 2 outputs \(A, B\), got "
                                        rf"{n_buffers} buffers"):
        function.call_into(PLANT_INPUTS, [np.empty((3, 3))] * n_buffers)


def test_the_wrapper_takes_inputs_by_name(backend):
    assert list(inspect.signature(backend.plant).parameters) == ["s", "u", "r", "scale"]
    s, u, r, scale = PLANT_INPUTS
    np.testing.assert_array_equal(backend.plant(s, u, scale=scale, r=r),
                                  backend.plant(*PLANT_INPUTS))
    with pytest.raises(TypeError, match=r"plant takes 4 inputs \(s, u, r, scale\), got 5: "
                                        r".*unexpected keyword argument 'radius'"):
        backend.plant(s, u, r, scale, radius=r)
    with pytest.raises(TypeError, match=r"plant takes 4 inputs .*got 3: .*missing a required "
                                        r"argument: 'scale'"):
        backend.plant(s, u, r=r)


# --- inputs ---------------------------------------------------------------------------

@pytest.mark.parametrize("index, value, what", [
    (1, None, r"input 'u' is None; it needs 2x1 numbers"),
    (2, "1.5", r"input 'r' must be real numbers, got the string '1.5'"),
    (2, b"1", r"input 'r' must be real numbers, got the string b'1'"),
    (3, object(), r"input 'scale' must be real numbers, got an object of type object"),
    (1, [1.0, None], r"input 'u' must be real numbers, got a sequence holding non-numbers"),
    (1, ["1", "2"], r"input 'u' must be real numbers, got strings"),
    (0, np.array([1, 2, 3], dtype=complex), r"input 's' must be real numbers, got complex"),
    (0, [[1.0, 2.0], [3.0]], r"input 's' is not an array of numbers"),
], ids=["None", "str", "bytes", "object", "list-with-None", "list-of-str", "complex", "ragged"])
def test_an_input_that_is_not_numbers_is_a_type_error_naming_it(guarded, index, value, what):
    inputs = list(PLANT_INPUTS)
    inputs[index] = value
    with pytest.raises(TypeError, match=rf"^plant: {what}"):
        guarded("plant")(*inputs)


def test_an_input_of_the_wrong_size_is_a_value_error_naming_it(guarded):
    with pytest.raises(ValueError, match=r"^plant: input 'u' needs 2x1 values, got shape \(3,\)"):
        guarded("plant")(PLANT_INPUTS[0], [1.0, 2.0, 3.0], 1.0, 0.5)


@pytest.mark.parametrize("inputs", [
    (np.array([0.1, -0.2, 0.3], dtype=np.float32), np.array([1.0, 0.5], dtype=np.float32),
     np.float32(1.0), np.float32(0.5)),
    ([0, 0, 1], [1, 2], 1, 0),
    (np.array([0.1, -0.2, 0.3], dtype=object), [Fraction(1, 2), 0.5], 1.0, True),
    (np.array([0.3, -0.2, 0.1])[::-1], np.array([[1.0], [0.5]]), np.array([[1.0]]), 0.5),
], ids=["float32", "int", "object-of-numbers", "reversed-view-and-columns"])
def test_inputs_of_other_dtypes_and_layouts_are_converted(backend, inputs):
    as_float = [np.asarray(v, dtype=np.float64) for v in inputs]
    expected = _expected(backend, "plant", as_float)
    np.testing.assert_allclose(backend.function("plant")(*inputs)[0], expected[0],
                               rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_input_just_computes(backend, bad):
    inputs = ([bad, 0.0, 0.3], [1.0, bad], 1.0, 0.5)
    (got,) = backend.function("plant")(*inputs)
    (expected,) = _expected(backend, "plant", inputs)
    assert not np.all(np.isfinite(got))
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    np.testing.assert_allclose(got[np.isfinite(expected)], expected[np.isfinite(expected)],
                               rtol=CODEGEN_RTOL)


# --- output buffers -----------------------------------------------------------------

def _strided():
    return np.zeros((3, 6))[:, ::2]  # 3x3 values, neither C- nor F-contiguous


def _read_only():
    a = np.zeros((3, 3))
    a.flags.writeable = False
    return a


def _misaligned():
    raw = np.zeros(9 * 8 + 1, dtype=np.uint8)
    return raw[1:].view(np.float64).reshape(3, 3)


@pytest.mark.parametrize("make, error, what", [
    (lambda: np.zeros((3, 3), dtype=np.float32), TypeError, r"must be float64 .*got float32"),
    (lambda: np.zeros((3, 3), dtype=">f8"), TypeError, r"must be float64 .*got >f8"),
    (lambda: np.zeros((3, 3), dtype=np.int64), TypeError, r"must be float64 .*got int64"),
    (lambda: [0.0] * 9, TypeError, r"must be a float64 numpy array or None, got list"),
    (_read_only, ValueError, r"is read-only"),
    (_strided, ValueError, r"is not contiguous"),
    (lambda: np.zeros((3, 2)), ValueError, r"needs a buffer of 3x3 values, got shape \(3, 2\)"),
    (lambda: np.zeros(10), ValueError, r"needs a buffer of 3x3 values, got shape \(10,\)"),
    (_misaligned, ValueError, r"is not aligned"),
], ids=["float32", "big-endian", "int64", "list", "read-only", "strided", "too-few", "too-many",
        "misaligned"])
def test_an_unsafe_output_buffer_is_refused_before_any_c_runs(guarded, make, error, what):
    buffer = make()
    before = np.array(buffer, copy=True)
    with pytest.raises(error, match=rf"^plant_jacobian: output 'A' {what}"):
        guarded(JACOBIAN).call_into(PLANT_INPUTS, [buffer, np.empty((3, 2))])
    np.testing.assert_array_equal(np.asarray(buffer), before)  # not a byte written


def test_outputs_that_share_memory_are_refused(guarded):
    storage = np.zeros(15)
    with pytest.raises(ValueError, match=r"^plant_jacobian: output 'B' shares memory"):
        guarded(JACOBIAN).call_into(PLANT_INPUTS, [storage[:9], storage[8:14]])
    s = np.array(PLANT_INPUTS[0])  # in place, C would read inputs it has overwritten
    with pytest.raises(ValueError, match=r"^plant: output 's_dot' shares memory"):
        guarded("plant").call_into([s, *PLANT_INPUTS[1:]], [s])


def test_the_guard_is_reached_by_a_valid_call(guarded):
    """The refusals above are refusals, not the guard: a valid call does reach it."""
    with pytest.raises(Untouchable):
        guarded(JACOBIAN).call_into(PLANT_INPUTS, [np.empty((3, 3)), None])


# --- valid calls ----------------------------------------------------------------------

@pytest.mark.parametrize("order", ["F", "C"])
def test_valid_buffers_are_filled_column_major(backend, order):
    A, B = np.full((3, 3), np.nan, order=order), np.full((3, 2), np.nan, order=order)
    backend.function(JACOBIAN).call_into(PLANT_INPUTS, [A, B])
    expected = _expected(backend, JACOBIAN, PLANT_INPUTS)
    for got, want in zip((A, B), expected):  # C writes the flat storage column by column
        flat = np.ravel(got, order="K")
        np.testing.assert_allclose(flat, want.ravel(order="F"), rtol=CODEGEN_RTOL,
                                   atol=CODEGEN_RTOL)


def test_none_means_not_computed(backend):
    B = np.full((3, 2), np.nan, order="F")
    backend.function(JACOBIAN).call_into(PLANT_INPUTS, [None, B])
    np.testing.assert_allclose(B, _expected(backend, JACOBIAN, PLANT_INPUTS)[1],
                               rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL)
    backend.function(JACOBIAN).call_into(PLANT_INPUTS, [None, None])  # nothing to compute


def test_calls_return_fresh_arrays_shaped_like_casadi(backend):
    A, B = backend.function(JACOBIAN)(*PLANT_INPUTS)
    assert A.shape == (3, 3) and B.shape == (3, 2) and A.dtype == B.dtype == np.float64
    s_dot = backend.plant(*PLANT_INPUTS)
    assert s_dot.shape == (3,)
    np.testing.assert_allclose(s_dot, _expected(backend, "plant", PLANT_INPUTS)[0].ravel(),
                               rtol=CODEGEN_RTOL)


def test_no_pointer_outlives_the_call(library, rng):
    """Inputs converted to temporaries are referenced while C runs and the argument
    tables hold no address after it (a later call could otherwise read freed memory)."""
    function = _fresh(library, "plant")
    for _ in range(50):  # fresh temporaries each time, of other dtypes: converted copies
        inputs = (rng.uniform(-1, 1, 3).astype(np.float32), list(rng.uniform(0, 1, 2)),
                  np.float32(1.0), 0.5)
        (got,) = function(*inputs)
        expected = _expected(library, "plant", [np.asarray(v, dtype=np.float64) for v in inputs])
        np.testing.assert_allclose(got, expected[0], rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL)
        assert all(function._arg[i] is None for i in range(4))
        assert function._res[0] is None


def test_one_wrapper_serves_many_threads(library, rng):
    """``library.plant`` runs the calling thread's instance (own work arrays), so one
    wrapper object can be shared by threads calling at once."""
    plant = library.plant
    assert library.plant is plant  # made once, then an ordinary attribute
    poses = rng.uniform(-1, 1, (N_THREAD_CALLS, 3))

    def run(pose):
        return plant(pose, [1.0, 0.5], 1.0, 0.5)

    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(run, poses))
    symbolic = library.symbolic("plant")
    for pose, got in zip(poses, results):
        expected = np.array(symbolic(pose, [1.0, 0.5], 1.0, 0.5)).ravel()
        np.testing.assert_allclose(got, expected, rtol=CODEGEN_RTOL, atol=CODEGEN_RTOL)
