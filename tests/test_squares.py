"""Squares (Widynski 2020) in CasADi double arithmetic: bit for bit the integer
reference on floats, numpy arrays, DM, CasADi's VM and compiled C (-O2, and
-O3 -ffast-math -march=native), and in the SIMD batch's lanes; the counter
packing, the keys, and the moments of uniform and normal."""

from __future__ import annotations

import ctypes
import itertools
import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from wmrgen.model._squares import (CHANNEL_BITS, MASK64, N_KEYS, PAPER_KEY, RUN_BITS, STEP_BITS,
                                   counter, halves, key_from_seed, normal, normal_pair,
                                   normal_reference, squares32, squares32_reference, squares_key,
                                   uniform)

N_RANDOM = 2000  # random (ctr, key) pairs per evaluator, besides the edge cases
N_COMPILED = 512  # counters through each compiled build
N_STATS = 100_000  # samples for the moments
#: Moments within 4 standard errors: a false alarm has probability 6e-5 per check,
#: and the draws are deterministic (the same counters and key every run) anyway.
SIGMAS = 4.0
NORMAL_MEAN_SE = 1 / math.sqrt(N_STATS)  # sd of the mean of n N(0, 1) samples
NORMAL_SD_SE = 1 / math.sqrt(2 * N_STATS)  # sd of their sample sd (mu4 = 3)
UNIFORM_SD = 1 / math.sqrt(12)
UNIFORM_MEAN_SE = UNIFORM_SD / math.sqrt(N_STATS)
UNIFORM_SD_SE = 1 / math.sqrt(60 * N_STATS)  # (mu4 - sigma^4) / (4 sigma^2 n), mu4 = 1/80
CORRELATION_SE = 1 / math.sqrt(N_STATS)  # sd of the sample correlation of independent pairs
#: normal in the SIMD lanes (libmvec log and cos, documented within 4 ulp each) against
#: scalar libm: measured log 1 ulp, cos 3 ulp, the product 4 ulp on 4096 counters.
LIBMVEC_ULPS = 8
FAST_MATH = ("-O3", "-ffast-math", "-march=native")
#: The SIMD batch's flags (wmrgen.codegen._batch.BATCH_FLAGS without -fPIC).
BATCH_FLAGS = ("-O3", "-march=native", "-mprefer-vector-width=512", "-ffast-math",
               "-fopenmp-simd")
LANES = 8

#: randomgen's squares-32-testset-1.csv and -2.csv (bashtage/randomgen, tests/data),
#: from Widynski's C: row i = squares32(2i) | squares32(2i + 1) << 32.
PUBLISHED = {0x3BC8BCA4D301945B: {0: 0x0E03102B5167EA8B, 1: 0x943AC4D0E59F61D7,
                                  2: 0x8DE3053855A66612, 999: 0x6210044B433F318A},
             0x32D1638D0D582ACF: {0: 0x4666B59384EF8BB4, 1: 0x8788C4C4366ADA38,
                                  2: 0x7C583714E651D0B4}}
EDGE_COUNTERS = (0, 1, 2, 2**32 - 1, 2**32, 2**32 + 1, 2**63 - 1, 2**63, MASK64 - 1, MASK64,
                 0xFFFFFFFF00000000, 0x00000000FFFFFFFF, 0x0000FFFF0000FFFF, 0xFFFF0000FFFF0000)
EDGE_KEYS = (PAPER_KEY, squares_key(0), squares_key(1), squares_key(2**32 - 1), 0, 1, MASK64,
             2**32 - 1, 0xFFFFFFFF00000000, *PUBLISHED)


def random_u64(rng) -> int:
    return int.from_bytes(rng.bytes(8), "little")


def cases(rng, n=N_RANDOM):
    """(ctr, key) pairs: every edge counter with every edge key, then n random counters,
    half with random 64-bit words as keys, half with keys of random seeds."""
    pairs = list(itertools.product(EDGE_COUNTERS, EDGE_KEYS))
    for i in range(n):
        key = random_u64(rng) if i % 2 else squares_key(int(rng.integers(0, 2**32)))
        pairs.append((random_u64(rng), key))
    return pairs


def columns(pairs):
    """(ctr_hi, ctr_lo, key_hi, key_lo) as four float arrays."""
    return np.array([(*halves(c), *halves(k)) for c, k in pairs]).T


def reference(pairs):
    return np.array([float(squares32_reference(c, k)) for c, k in pairs])


def admissible(key: int) -> bool:
    """The paper's rules: nibble 0 odd, nibbles 0-7 distinct and nonzero, nibbles 8-15
    nonzero and each unlike the one below it."""
    nibbles = [(key >> (4 * i)) & 0xF for i in range(16)]
    return (nibbles[0] % 2 == 1 and 0 not in nibbles and len(set(nibbles[:8])) == 8
            and all(nibbles[i] != nibbles[i - 1] for i in range(8, 16)))


def test_reference_reproduces_published_outputs():
    for key, rows in PUBLISHED.items():
        for i, expected in rows.items():
            got = squares32_reference(2 * i, key) | squares32_reference(2 * i + 1, key) << 32
            assert got == expected, f"key {key:#x}, row {i}: {got:#x} != {expected:#x}"


def test_python_floats_match_reference_bit_for_bit(rng):
    for c, k in cases(rng):
        got = squares32(*halves(c), *halves(k))
        assert got == squares32_reference(c, k), (hex(c), hex(k))


def test_dm_matches_reference_bit_for_bit(rng):
    pairs = cases(rng, 200)
    got = squares32(*(ca.DM(column).T for column in columns(pairs)))
    assert isinstance(got, ca.DM)
    np.testing.assert_array_equal(np.asarray(got).ravel(), reference(pairs))


def test_numpy_arrays_match_reference_bit_for_bit(rng):
    pairs = cases(rng)
    c = columns(pairs)
    out = squares32(*c)
    assert isinstance(out, np.ndarray) and out.shape == (len(pairs),)
    np.testing.assert_array_equal(out, reference(pairs))
    u = uniform(*c)
    np.testing.assert_array_equal(u, (reference(pairs) + 0.5) / 2**32)
    assert np.all((u > 0) & (u < 1))
    odd = u * 2**33  # exact: (2 out + 1), an odd whole number
    assert np.all(odd == np.floor(odd)) and np.all(np.fmod(odd, 2) == 1)


def rng_function():
    """(squares32, uniform, normal) of a symbolic counter and key, one input of 4."""
    a = ca.SX.sym("a", 4)
    return ca.Function("rng", [a], [ca.vertcat(squares32(*ca.vertsplit(a)),
                                               uniform(*ca.vertsplit(a)),
                                               normal(*ca.vertsplit(a)))])


def expected_outputs(pairs):
    """(squares32, uniform, normal) of each pair on Python integers and math's libm;
    normal counters are taken mod 2^63 (normal needs c < 2^63)."""
    out = reference(pairs)
    return np.array([out, (out + 0.5) / 2**32,
                     [normal_reference(c, k) for c, k in pairs]]).T


def normal_inputs(pairs):
    """The pairs with counters mod 2^63, so that every output of rng_function is defined."""
    return [(c & (2**63 - 1), k) for c, k in pairs]


def test_vm_matches_reference_bit_for_bit(rng):
    pairs = normal_inputs(cases(rng))
    f = rng_function()
    got = np.array(f.map(len(pairs))(columns(pairs))).T
    np.testing.assert_array_equal(got, expected_outputs(pairs))


def test_a_constant_key_folds_into_the_graph_bit_for_bit(rng):
    key = squares_key(20261212)
    ctr = ca.SX.sym("ctr", 2)
    f = ca.Function("sq", [ctr], [squares32(ctr[0], ctr[1], *halves(key))])
    assert f.n_instructions() < rng_function().n_instructions()
    pairs = [(c, key) for c, _ in cases(rng, 500)]
    got = np.array(f.map(len(pairs))(columns(pairs)[:2])).ravel()
    np.testing.assert_array_equal(got, reference(pairs))


def compiler() -> str:
    path = shutil.which("gcc") or shutil.which("cc")
    assert path, "the test machine needs a C compiler"
    return path


def shared_library(directory, name, source, flags):
    """Compile ``source`` with ``flags`` to an object, link it without them: with
    -ffast-math on the link line GCC adds crtfastmath.o, which would switch this
    whole process to flush-to-zero when the library loads."""
    cc = compiler()
    obj, library = directory / f"{name}.o", directory / f"{name}.so"
    subprocess.run([cc, *flags, "-fPIC", "-c", str(source), "-o", str(obj)], check=True,
                   capture_output=True)
    subprocess.run([cc, "-shared", str(obj), "-o", str(library), "-lm"], check=True,
                   capture_output=True)
    return library


@pytest.fixture(scope="module")
def compiled_cases():
    rng = np.random.default_rng(7)
    pairs = normal_inputs(cases(rng, N_COMPILED))
    return pairs, columns(pairs), expected_outputs(pairs)


@pytest.mark.parametrize("flags", [("-O2",), FAST_MATH], ids=["O2", "fast-math"])
def test_compiled_c_matches_reference_bit_for_bit(flags, compiled_cases, tmp_path):
    pairs, inputs, expected = compiled_cases
    mapped = rng_function().map(len(pairs))
    source = tmp_path / "rng_map.c"
    generator = ca.CodeGenerator(source.name, {"with_header": False})
    generator.add(mapped)
    generator.generate(f"{tmp_path}/")
    library = shared_library(tmp_path, "rng_map", source, flags)
    got = np.array(ca.external(mapped.name(), str(library))(inputs)).T
    np.testing.assert_array_equal(got, expected)


def lanes_source(f: ca.Function) -> str:
    """C of ``kernel(in, out, n_blocks)``: ``f`` (one input of 4, one output of 3) on
    blocks of LANES counters, emitted by the SIMD batch's own lane loops."""
    from wmrgen.codegen._batch import lane_loops

    body = lane_loops(f, ("IN",), ("OUT",), "w", 4)
    return f"""#include <math.h>
#define LANES {LANES}
void kernel(const double *in, double *out, int n_blocks) {{
  double IN[4][LANES], OUT[3][LANES], w[{f.sz_w()}][LANES];
  for (int b = 0; b < n_blocks; ++b) {{
    for (int i = 0; i < LANES; ++i)
      for (int k = 0; k < 4; ++k) IN[k][i] = in[(b * LANES + i) * 4 + k];
{body}
    for (int i = 0; i < LANES; ++i)
      for (int k = 0; k < 3; ++k) out[(b * LANES + i) * 3 + k] = OUT[k][i];
  }}
}}
"""


def test_simd_lanes_exact_uniforms_and_lane_independent_normals(compiled_cases, tmp_path):
    """The batch's lanes (-ffast-math, libmvec): squares32 and uniform bit for bit;
    normal within LIBMVEC_ULPS of scalar libm, and the same bits in every lane."""
    pairs, inputs, expected = compiled_cases
    n = len(pairs) // LANES * LANES
    source = tmp_path / "lanes.c"
    source.write_text(lanes_source(rng_function()))
    kernel = ctypes.CDLL(str(shared_library(tmp_path, "lanes", source, BATCH_FLAGS))).kernel

    def run(rows):
        rows = np.ascontiguousarray(rows)
        out = np.zeros((len(rows), 3))
        kernel(rows.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p),
               ctypes.c_int(len(rows) // LANES))
        return out

    rows = inputs.T[:n]
    got = run(rows)
    np.testing.assert_array_equal(got[:, :2], expected[:n, :2])
    ulps = np.abs(got[:, 2] - expected[:n, 2]) / np.spacing(np.abs(expected[:n, 2]))
    assert ulps.max() <= LIBMVEC_ULPS, f"normal {ulps.max():g} ulp from scalar libm"
    shuffle = np.random.default_rng(1).permutation(n)
    np.testing.assert_array_equal(run(rows[shuffle]), got[shuffle])


def test_counter_packs_run_step_channel_exactly(rng):
    widths = (RUN_BITS, STEP_BITS, CHANNEL_BITS)
    assert sum(widths) == 63, "normal draws at 2c + 1, which must fit in 64 bits"
    edges = [(0, 1, 2**27 - 1), (0, 1, 2**28 - 1, 2**28, 2**32 - 1), (0, 1, 15)]
    triples = list(itertools.product(*edges))
    triples += [tuple(int(rng.integers(0, 2**w)) for w in widths) for _ in range(500)]
    run, step, channel = ca.SX.sym("run"), ca.SX.sym("step"), ca.SX.sym("channel")
    f = ca.Function("counter", [run, step, channel], [ca.vertcat(*counter(run, step, channel))])
    symbolic = np.array(f.map(len(triples))(*np.array(triples, dtype=float).T)).T
    numeric = np.array(counter(*np.array(triples, dtype=float).T)).T
    expected = [r << 36 | s << 4 | c for r, s, c in triples]
    np.testing.assert_array_equal(symbolic, [halves(c) for c in expected])
    np.testing.assert_array_equal(numeric, symbolic)
    assert len(set(expected)) == len(set(triples)), "distinct triples share a counter"
    assert tuple(map(float, counter(2**27 - 1, 2**32 - 1, 15))) == halves(2**63 - 1)
    assert tuple(map(float, counter(0, 0, 0))) == (0.0, 0.0)


def test_normal_pair_is_normal_and_its_sine_half(rng):
    pairs = normal_inputs(cases(rng, 100))
    c = columns(pairs)
    first, second = normal_pair(*c)
    np.testing.assert_array_equal(first, normal(*c))
    largest = math.sqrt(-2 * math.log(2**-33))  # u1 = 2^-33 where squares32 gives 0
    assert np.all(np.isfinite(second))
    assert np.all(np.hypot(first, second) <= largest * (1 + 4 * np.finfo(float).eps))


@pytest.fixture(scope="module")
def samples():
    """uniform (channel 0) and normal (channel 1) at run 5, steps 0 .. N_STATS - 1,
    key of seed 20261212, on the VM."""
    step = ca.SX.sym("step")
    key = key_from_seed(20261212)
    f = ca.Function("draws", [step], [uniform(*counter(5, step, 0), *key),
                                      normal(*counter(5, step, 1), *key)])
    u, z = f.map(N_STATS)(np.arange(N_STATS, dtype=float)[None, :])
    return np.asarray(u).ravel(), np.asarray(z).ravel()


def test_uniform_moments(samples):
    u, _ = samples
    assert np.all((u > 0) & (u < 1))
    mean, sd = u.mean(), u.std(ddof=1)
    print(f"uniform: mean {mean:.6f} (se {UNIFORM_MEAN_SE:.1e}), sd {sd:.6f} "
          f"(1/sqrt(12) = {UNIFORM_SD:.6f}, se {UNIFORM_SD_SE:.1e})")
    assert abs(mean - 0.5) < SIGMAS * UNIFORM_MEAN_SE
    assert abs(sd - UNIFORM_SD) < SIGMAS * UNIFORM_SD_SE


def test_normal_moments_and_independence_of_consecutive_steps(samples):
    _, z = samples
    mean, sd = z.mean(), z.std(ddof=1)
    lag1 = np.corrcoef(z[:-1], z[1:])[0, 1]
    print(f"normal: mean {mean:.6f} (se {NORMAL_MEAN_SE:.1e}), sd {sd:.6f} "
          f"(se {NORMAL_SD_SE:.1e}), lag-1 correlation {lag1:.2e} (se {CORRELATION_SE:.1e})")
    assert abs(mean) < SIGMAS * NORMAL_MEAN_SE
    assert abs(sd - 1) < SIGMAS * NORMAL_SD_SE
    assert abs(lag1) < SIGMAS * CORRELATION_SE


def test_keys_of_seeds_are_admissible_and_distinct(rng):
    assert admissible(PAPER_KEY) and not admissible(0x212121212121212F)
    seeds = sorted({0, 1, 2, 2**31, 2**32 - 1, *map(int, rng.integers(0, 2**32, 3000))})
    keys = [squares_key(s) for s in seeds]
    assert all(admissible(k) for k in keys)
    assert len(set(keys)) == len(keys)
    assert [squares_key(s) for s in seeds[:10]] == keys[:10], "not deterministic"
    assert key_from_seed(seeds[0]) == halves(keys[0])
    assert abs(np.mean([k.bit_count() for k in keys]) - 32) < 4  # roughly half ones
    assert N_KEYS > 2**57


@pytest.mark.parametrize("seed", [-1, 2**32, 1.0, True, "7"])
def test_a_seed_outside_32_bits_is_refused(seed):
    with pytest.raises(ValueError, match="seed"):
        squares_key(seed)
