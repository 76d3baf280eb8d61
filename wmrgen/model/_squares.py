"""Counter-based random numbers in CasADi double arithmetic: Widynski's Squares
(2020, arXiv:2004.06278), the 32-bit output of 4 rounds, mod 2^64 throughout::

    y = x = ctr key,   z = y + key
    x = rot(x^2 + y),  x = rot(x^2 + z),  x = rot(x^2 + y)        (rounds 1-3)
    out = (x^2 + z) >> 32                                           (round 4)

where rot swaps the two 32-bit halves. SX has only double operations, so a
64-bit word is a pair (hi, lo) of doubles holding integers in [0, 2^32); rot
swaps the pair, and products mod 2^64 are built from 16-bit limbs so that
every intermediate is an integer below 2^50 (exact in a double), carried with
floor (t / 2^k is exact, so q = floor(t / 2^k) and t - 2^k q are exact). The
output then equals the integer reference bit for bit on every evaluator: Python
floats, numpy arrays, DM, CasADi's VM and compiled C. Every sum between two
floors has terms that are whole numbers whose absolute values sum to < 2^53,
so reassociation and FMA contraction (-ffast-math) cannot change it either.

Built on it, with c = ``counter(run, step, channel)``::

    uniform(c) = (out(c) + 1/2) / 2^32                        in (0, 1), exact
    normal(c)  = sqrt(-2 log u1) cos(2 pi u2),  u1 = uniform(2c), u2 = uniform(2c + 1)

(Box-Muller; |normal| <= sqrt(66 log 2) = 6.76). The uniforms are exact; the
normal adds one rounding each of log, sqrt, cos and two products, so it is bit
for bit the same wherever the same libm computes log and cos (Python, the VM,
scalar C), and within a few ulp under a vector libm (libmvec).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

MASK32 = 0xFFFFFFFF
MASK64 = 0xFFFFFFFFFFFFFFFF
B16 = 65536.0  # 2^16, the limb base
B32 = 4294967296.0  # 2^32, the word base
#: Bit widths of the counter c = run 2^36 + step 2^4 + channel, c < 2^63 (so 2c + 1
#: of the normal's second draw fits in 64 bits): channel in bits 0-3, step in
#: bits 4-35 (2^32 steps: 497 days at 10 ms), run in bits 36-62.
CHANNEL_BITS, STEP_BITS, RUN_BITS = 4, 32, 27
#: The Squares paper's key: lower 8 nibbles distinct, nonzero, the lowest odd.
PAPER_KEY = 0xC58EFD154CE32F6D


def _floor(x):
    """floor, elementwise on numpy arrays (ca.floor would return a DM column)."""
    return np.floor(x) if isinstance(x, np.ndarray) else ca.floor(x)


def _call(name, x):
    """ca.<name>(x), or np.<name>(x) on a numpy array."""
    return getattr(np if isinstance(x, np.ndarray) else ca, name)(x)


def _divmod(t, base):
    """(floor(t / base), t mod base) of a whole number 0 <= t < 2^53, base = 2^k.

    t / base only moves the exponent (exact); floor of an exact value is exact;
    q base is exact (q < 2^(53-k)) and t - q base is the remainder, in [0, base),
    so it is exact too (also fused into one FMA).
    """
    q = _floor(t / base)
    return q, t - q * base


def _low_product(xl, yl, cl):
    """(p1h, carry, lo, y1, y0): xl yl + cl = (p1h + carry) 2^32 + lo, for whole
    xl, yl, cl < 2^32, with yl = y1 2^16 + y0 (y1, y0 < 2^16) for the caller.

    xl y1 < 2^48 splits as p1h 2^16 + p1l (p1h < 2^32, p1l < 2^16), so
    xl yl + cl = xl y0 + p1l 2^16 + cl + p1h 2^32, and t = xl y0 + p1l 2^16 + cl
    < 2^48 + 2^32 + 2^32 < 2^49 splits as carry 2^32 + lo, carry < 2^17. The high
    word is left as two terms: the caller sums them again before its own floor.
    """
    y1, y0 = _divmod(yl, B16)
    p1h, p1l = _divmod(xl * y1, B16)
    carry, lo = _divmod(xl * y0 + p1l * B16 + cl, B32)
    return p1h, carry, lo, y1, y0


def _mul(xh, xl, yh, yl):
    """(hi, lo) of x y mod 2^64 for 64-bit x = (xh, xl), y = (yh, yl).

    x y = xh yh 2^64 (dropped) + (xh yl + xl yh) 2^32 + xl yl. With yl = y1 2^16 + y0
    and yh = g1 2^16 + g0: xh yl + xl yh = c0 + c1 2^16, c0 = xh y0 + xl g0 < 2^49,
    c1 = xh y1 + xl g1 < 2^49, and only c1 mod 2^16 reaches hi (2^16 c1 mod 2^32).
    The sum before the last floor is p1h + carry + c0 + m 2^16 < 2^32 + 2^17 + 2^49
    + 2^32 < 2^50.
    """
    p1h, carry, lo, y1, y0 = _low_product(xl, yl, 0.0)
    g1, g0 = _divmod(yh, B16)
    _, m = _divmod(xh * y1 + xl * g1, B16)
    _, hi = _divmod(p1h + carry + xh * y0 + xl * g0 + m * B16, B32)
    return hi, lo


def _square_add(xh, xl, ch, cl):
    """(hi, lo) of x^2 + c mod 2^64 for 64-bit x = (xh, xl), c = (ch, cl).

    As :func:`_mul` with y = x: the cross term 2 xh xl = c0 + c1 2^16 with
    c0 = 2 xh x0 < 2^49, c1 = 2 xh x1 < 2^49. The sum before the last floor is
    p1h + carry + c0 + m 2^16 + ch < 2^32 + 2^17 + 2^49 + 2^32 + 2^32 < 2^50.
    """
    p1h, carry, lo, x1, x0 = _low_product(xl, xl, cl)
    twice = 2 * xh
    _, m = _divmod(twice * x1, B16)
    _, hi = _divmod(p1h + carry + twice * x0 + m * B16 + ch, B32)
    return hi, lo


def _add(xh, xl, yh, yl):
    """(hi, lo) of x + y mod 2^64: xl + yl < 2^33, xh + yh + carry < 2^33 + 1."""
    carry, lo = _divmod(xl + yl, B32)
    _, hi = _divmod(xh + yh + carry, B32)
    return hi, lo


def squares32(ctr_hi, ctr_lo, key_hi, key_lo):
    """Squares' 32-bit output at counter ctr = ctr_hi 2^32 + ctr_lo under key
    key_hi 2^32 + key_lo, as a double holding an integer in [0, 2^32).

    Each half is a whole number in [0, 2^32): floats, numpy arrays, DM or SX.
    Bit for bit :func:`squares32_reference`.
    """
    yh, yl = _mul(ctr_hi, ctr_lo, key_hi, key_lo)
    zh, zl = _add(yh, yl, key_hi, key_lo)
    xh, xl = _square_add(yh, yl, yh, yl)
    xh, xl = _square_add(xl, xh, zh, zl)  # rot(x), then round 2
    xh, xl = _square_add(xl, xh, yh, yl)  # rot(x), then round 3
    hi, _ = _square_add(xl, xh, zh, zl)  # rot(x), then round 4 keeps the high word
    return hi


def uniform(ctr_hi, ctr_lo, key_hi, key_lo):
    """(out + 1/2) / 2^32 in (0, 1) [-]: odd multiples of 2^-33, never 0 or 1.

    out + 1/2 < 2^33 and the division by 2^32 are exact.
    """
    return (squares32(ctr_hi, ctr_lo, key_hi, key_lo) + 0.5) / B32


def _draw_pair(ctr_hi, ctr_lo):
    """Counters 2c and 2c + 1 as (hi, lo) pairs, for c < 2^63.

    2 lo < 2^33 splits exactly; 2 hi + carry < 2^32 as hi < 2^31; 2c is even,
    so 2c + 1 only sets bit 0 of its low word.
    """
    carry, lo = _divmod(2 * ctr_lo, B32)
    hi = 2 * ctr_hi + carry
    return (hi, lo), (hi, lo + 1)


def normal_pair(ctr_hi, ctr_lo, key_hi, key_lo):
    """Two independent standard normals (r cos a, r sin a) [-] by Box-Muller from
    u1 = uniform(2c), u2 = uniform(2c + 1): r = sqrt(-2 log u1), a = 2 pi u2.

    The counter c must be < 2^63 (:func:`counter` keeps it so); a counter used
    here should not also feed :func:`uniform` (2c, 2c + 1 are its draws).
    """
    first, second = _draw_pair(ctr_hi, ctr_lo)
    u1 = uniform(*first, key_hi, key_lo)
    u2 = uniform(*second, key_hi, key_lo)
    radius = _call("sqrt", -2 * _call("log", u1))
    angle = (2 * math.pi) * u2
    return radius * _call("cos", angle), radius * _call("sin", angle)


def normal(ctr_hi, ctr_lo, key_hi, key_lo):
    """One standard normal [-] at counter c < 2^63: the cosine half of
    :func:`normal_pair` (the sine half is not formed, so one sin less)."""
    first, second = _draw_pair(ctr_hi, ctr_lo)
    u1 = uniform(*first, key_hi, key_lo)
    u2 = uniform(*second, key_hi, key_lo)
    return _call("sqrt", -2 * _call("log", u1)) * _call("cos", (2 * math.pi) * u2)


def counter(run, step, channel):
    """(hi, lo) of c = run 2^36 + step 2^4 + channel, for whole numbers
    run < 2^27, step < 2^32, channel < 16 (floats, numpy arrays, DM or SX).

    step = s1 2^28 + s0 exactly (step < 2^32); lo = s0 2^4 + channel < 2^32 and
    hi = run 2^4 + s1 < 2^31, so c < 2^63. Values out of range alias silently.
    """
    s1, s0 = _divmod(step, 2.0 ** (32 - CHANNEL_BITS))
    return run * 2.0 ** CHANNEL_BITS + s1, s0 * 2.0 ** CHANNEL_BITS + channel


def halves(value: int) -> tuple[float, float]:
    """(hi, lo) doubles of a 64-bit integer."""
    if not 0 <= value <= MASK64:
        raise ValueError(f"{value!r} is not a 64-bit unsigned integer")
    return float(value >> 32), float(value & MASK32)


def squares32_reference(ctr: int, key: int) -> int:
    """Squares' 32-bit output on Python integers, as in the paper."""
    x = y = (ctr * key) & MASK64
    z = (y + key) & MASK64
    for add in (y, z, y):
        x = (x * x + add) & MASK64
        x = (x >> 32) | ((x << 32) & MASK64)
    return ((x * x + z) & MASK64) >> 32


def normal_reference(ctr: int, key: int) -> float:
    """:func:`normal` on Python integers and math's libm (the same log and cos as
    the VM's and scalar C's on one machine)."""
    u1 = (squares32_reference(2 * ctr, key) + 0.5) / B32
    u2 = (squares32_reference(2 * ctr + 1, key) + 0.5) / B32
    return math.sqrt(-2 * math.log(u1)) * math.cos((2 * math.pi) * u2)


def _splitmix64(state: int) -> int:
    """splitmix64's output for ``state`` (Steele, Lea and Flood 2014): a bijection."""
    z = (state + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def _fmix32(h: int) -> int:
    """MurmurHash3's 32-bit finaliser: a bijection of [0, 2^32)."""
    h = ((h ^ (h >> 16)) * 0x85EBCA6B) & MASK32
    h = ((h ^ (h >> 13)) * 0xC2B2AE35) & MASK32
    return h ^ (h >> 16)


#: Number of keys the paper's rules admit: 8 lowest nibbles (odd), 14 x 13 x ... x 8
#: for nibbles 1-7 (distinct, nonzero, unlike nibble 0), 14 for each of nibbles 8-15
#: (nonzero, unlike the nibble below): 2.04e17, about 2^57.5.
N_KEYS = 8 * math.perm(14, 7) * 14 ** 8
#: Multiplier and offset of the affine bijection of [0, N_KEYS) in :func:`squares_key`
#: (the multiplier is splitmix64's first, coprime to N_KEYS = 2^18 3^3 5 7^9 11 13).
KEY_SPREAD, KEY_OFFSET = 0xBF58476D1CE4E5B9, 0x9E3779B97F4A7C15


def squares_key(seed: int) -> int:
    """The Squares key of ``seed`` (0 <= seed < 2^32), distinct for distinct seeds.

    The paper's key generator (as randomgen's generate_keys documents it, and as
    PAPER_KEY shows): nibble 0 (least significant) odd; nibbles 1-7 nonzero and
    distinct from each other and from nibble 0; nibbles 8-15 nonzero, each unlike
    the nibble below it. J = fmix32(seed) 2^25 + (splitmix64(seed) >> 39) < 2^57 is
    injective in the seed; I = (KEY_SPREAD J + KEY_OFFSET) mod N_KEYS, a bijection,
    spreads it over all keys (a small J alone would give regular upper nibbles,
    0x2121...); I read as a mixed-radix number, lowest digit first, chooses each
    nibble among the values the rules leave: a bijection of [0, N_KEYS) onto the
    admissible keys.
    """
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= MASK32:
        raise ValueError(f"seed must be an integer in [0, 2^32), got {seed!r}")
    index = (_fmix32(seed) << 25) | (_splitmix64(seed) >> 39)
    index = (KEY_SPREAD * index + KEY_OFFSET) % N_KEYS
    index, first = divmod(index, 8)
    nibbles = [2 * first + 1]
    pool = [v for v in range(1, 16) if v != nibbles[0]]
    for _ in range(7):
        index, pick = divmod(index, len(pool))
        nibbles.append(pool.pop(pick))
    for _ in range(8):
        index, pick = divmod(index, 14)
        nibbles.append(pick + 1 + (pick + 1 >= nibbles[-1]))
    return sum(v << (4 * i) for i, v in enumerate(nibbles))


def key_from_seed(seed: int) -> tuple[float, float]:
    """(key_hi, key_lo) doubles of :func:`squares_key` (``seed``)."""
    return halves(squares_key(seed))
