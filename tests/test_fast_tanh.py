"""The tanh of the generated C (templates/tanh.c.in, Cephes' algorithm) against a
correctly rounded tanh (mpmath at 60 digits), and what the code generator does with it."""

from __future__ import annotations

import ctypes
import math
import subprocess

import mpmath
import numpy as np
import pytest

from wmrgen.codegen._build import find_compiler
from wmrgen.codegen._generate import with_fast_tanh
from wmrgen.codegen._templates import render

#: Cephes states a peak relative error of 2.6e-16 (about 1.2 ulp) for its tanh on
#: IEEE doubles; 2 ulp of the correctly rounded value leaves room for exp's own ulp.
MAX_ULP = 2


@pytest.fixture(scope="module")
def fast_tanh(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tanh")
    source = directory / "tanh.c"
    source.write_text("#include <math.h>\n" + render("tanh.c.in") +
                      "void tanh_all(const double* x, double* y, long n) {\n"
                      "  for (long i = 0; i < n; ++i) y[i] = wmrgen_tanh(x[i]);\n}\n")
    library = directory / "libtanh.so"
    subprocess.run([find_compiler(), "-O3", "-fno-math-errno", "-fPIC", "-shared", "-o",
                    str(library), str(source), "-lm"], check=True)
    function = ctypes.CDLL(str(library)).tanh_all
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]

    def evaluate(x):
        x = np.ascontiguousarray(x, dtype=np.float64)
        y = np.empty_like(x)
        function(x.ctypes.data, y.ctypes.data, len(x))
        return y
    return evaluate


def _ulps(got: float, exact) -> float:
    """|got - exact| in units of the last place of the double nearest exact."""
    nearest = float(exact)
    return float(abs(mpmath.mpf(got) - exact) / math.ulp(nearest)) if nearest else abs(got)


def test_within_two_ulp_of_the_correctly_rounded_tanh(fast_tanh, rng):
    mpmath.mp.dps = 60
    x = np.concatenate([rng.uniform(-0.7, 0.7, 4000),      # the rational branch and its edge
                        rng.uniform(-25.0, 25.0, 4000),     # the exp branch
                        np.array([0.625, -0.625, np.nextafter(0.625, 0), 1e-300, 5e-324,
                                  19.06, 22.0, 400.0]),
                        10.0 ** rng.uniform(-300, 1, 1000)])
    y = fast_tanh(x)
    worst = max(_ulps(got, mpmath.tanh(mpmath.mpf(float(v)))) for v, got in zip(x, y))
    print(f"largest error of wmrgen_tanh: {worst:.2f} ulp over {len(x)} points")
    assert worst <= MAX_ULP


def test_special_values_and_bounds(fast_tanh):
    y = fast_tanh([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e308, -1e308])
    assert np.isnan(y[0]) and list(y[1:3]) == [1.0, -1.0]
    assert y[3] == 0.0 and math.copysign(1.0, y[4]) == -1.0  # odd, even at zero
    assert list(y[5:]) == [1.0, -1.0]
    x = np.linspace(-40, 40, 200001)
    assert np.all(np.abs(fast_tanh(x)) <= 1.0)  # the normaliser's |n| <= E rests on it


def test_generator_reroutes_tanh_and_leaves_atanh():
    text = "#include <math.h>\nint f(double* a) { a[0]=tanh(a[1]); a[2]=atanh(a[3]); return 0; }\n"
    out = with_fast_tanh(text)
    assert "a[0]=wmrgen_tanh(a[1])" in out and "a[2]=atanh(a[3])" in out
    assert out.index("static inline double wmrgen_tanh") > out.index("#include <math.h>")
    assert with_fast_tanh("int g(void) { return 0; }\n") == "int g(void) { return 0; }\n"


def test_the_rewrite_enters_the_cache_key(monkeypatch):
    """A build made before a change of the tanh is not reused after it."""
    import inspect

    from wmrgen.codegen import _build

    before = _build._rewrite_digest()
    assert before in _build.CASADI_GENERATOR.identity
    original = inspect.getsource
    monkeypatch.setattr(inspect, "getsource", lambda obj: original(obj) + (
        "\n# edited\n" if obj is with_fast_tanh else ""))
    assert _build._rewrite_digest() != before
