"""Careful hand-written C baseline of the benchmark workload (careful.c, careful_batch.c).

One configuration only: BFLBC + composite compensation + NDOB + circle + "paper" slip,
`continuous` mode (RK4 of the whole loop), parameters in benchmarks/layout.py order
(``hand_vector(scenario)``). Per RK4 stage one sincos(theta) shared by errors, law,
compensation, disturbance and plant; cos/sin(e_theta) by the angle-difference identity
from the reference's dx_r/v_r, dy_r/v_r (atan2 only for recorded signals); the two
normaliser logistics from one exp and tanh as 1 - 2/(1 + exp(2u)); the reference once per
distinct time (t + dt/2, and t + dt reused as the next step's t); parameter-only constants
hoisted; signals of grid point k from stage 1. careful_batch runs 8 lanes (X[5][8]) per
`#pragma omp simd` step loop, vectorised to glibc libmvec zmm calls, with the reference
tabulated once per call for all runs and only the 6 sweep metrics reduced per run.
"""

from __future__ import annotations

import ctypes
import pathlib
import subprocess

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
FLAGS_SINGLE = ("-O3", "-march=native", "-fno-math-errno", "-fPIC", "-shared")
# -fno-builtin-sin/cos: GCC 12 otherwise merges sin+cos into cexpi before the vectoriser,
# which then cannot vectorise the loop; with them each maps to its libmvec clone.
FLAGS_BATCH = ("-O3", "-march=native", "-mprefer-vector-width=512", "-ffast-math",
               "-fopenmp-simd", "-fno-builtin-sin", "-fno-builtin-cos", "-fPIC")
N_METRICS = 6
METRIC_NAMES = ("peak_abs_v", "peak_abs_w", "final_abs_e_D", "final_abs_e_L",
                "final_abs_e_theta", "rms_pos_err_last10s")

_dp = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_dp)


class Careful:
    """The two compiled variants, loaded with ctypes."""

    def __init__(self, single_so: pathlib.Path, batch_so: pathlib.Path):
        self._single = ctypes.CDLL(str(single_so))
        self._batch = ctypes.CDLL(str(batch_so))
        self._sim = self._single.careful_simulate
        self._sim.restype = None
        self._sim.argtypes = [_dp, _dp, ctypes.c_long, _dp]
        self._bat = self._batch.careful_batch
        self._bat.restype = ctypes.c_int
        self._bat.argtypes = [_dp, _dp, ctypes.c_long, ctypes.c_long, ctypes.c_long, _dp]

    def simulate(self, X0, p, n_points: int) -> np.ndarray:
        """(n_points, 19) signals in hand_written.c's order from X0 = (x, y, theta, z_x, z_y)."""
        X0 = np.ascontiguousarray(X0, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        y = np.empty((int(n_points), 19))
        self._sim(_ptr(X0), _ptr(p), int(n_points), _ptr(y))
        return y

    def batch(self, X0s, p, n_points: int, k_first: int) -> np.ndarray:
        """(n_runs, 6) metrics (METRIC_NAMES) for X0s (n_runs, 5), n_runs a multiple of 8,
        one shared parameter vector p; the RMS is over grid points k >= k_first."""
        X0s = np.ascontiguousarray(X0s, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        n_runs = X0s.shape[0]
        metrics = np.empty((n_runs, N_METRICS))
        if self._bat(_ptr(X0s), _ptr(p), int(n_points), n_runs, int(k_first), _ptr(metrics)):
            raise ValueError("careful_batch: n_runs must be a multiple of 8 (or out of memory)")
        return metrics


def build(tmpdir) -> Careful:
    """Compile careful.c and careful_batch.c into tmpdir with the stated flags and load them.

    The batch object is linked without -ffast-math, so crtfastmath.o (FTZ/DAZ for the whole
    process) is not pulled in."""
    tmp = pathlib.Path(tmpdir)
    single_so, batch_o, batch_so = tmp / "careful.so", tmp / "careful_batch.o", tmp / "careful_batch.so"
    subprocess.run(["cc", *FLAGS_SINGLE, str(HERE / "careful.c"), "-o", str(single_so), "-lm"],
                   check=True)
    subprocess.run(["cc", *FLAGS_BATCH, "-c", str(HERE / "careful_batch.c"), "-o", str(batch_o)],
                   check=True)
    subprocess.run(["cc", "-shared", str(batch_o), "-o", str(batch_so), "-lm"], check=True)
    return Careful(single_so, batch_so)
