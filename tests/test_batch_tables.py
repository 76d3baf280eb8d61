"""The batch kernel's tabulated reference: where every run of a call shares the path
(and dt), the reference is computed once for all runs, and each run's figures equal
the same run's in a call whose runs differ in the path (each lane then computes its
own) to the rounding of the kernel's -ffast-math."""

from __future__ import annotations

import numpy as np

import wmrgen
from wmrgen._metrics import Tracker
from wmrgen.codegen._batch import LANES, batch_source, batch_data, batch_functions, load_batch

N_RUNS = 2 * LANES
#: The two step variants are the same operations on the same values (the graphs are
#: bit-identical), but the kernel's -ffast-math lets GCC contract and reorder each its
#: own way: an ulp per step, which over the run grows to 7.5e-14 (measured) on the
#: observer's error |d_hat - d|, a difference of two ~0.2 m/s values. 100x margin,
#: still 10x below what a batch is held to against the scalar run (test_batch).
TABLES_ATOL = 1e-11
#: ... and on the sums of squares over the windows (~5e4 m^2): 2.5e-15 relative, measured.
TABLES_RTOL = 1e-13


def _calls(structure, scenario, rng):
    batch = load_batch(structure)
    poses = np.column_stack([rng.uniform(-1, 1, N_RUNS), rng.uniform(-1, 1, N_RUNS),
                             rng.uniform(-0.5, 0.5, N_RUNS)])
    P = np.tile(scenario.parameter_vector(), (N_RUNS, 1))
    P[:, [e.name for e in scenario.assembly.entries].index("gains.kD")] = rng.uniform(
        2, 4, N_RUNS)  # not read by the reference: the runs still share it
    n_points = scenario.n_steps + 1
    windows = Tracker(scenario["time.t_end"]).windows(scenario.dt, n_points)
    shared = batch.reductions(poses, P, n_points, windows)
    radius = [e.name for e in scenario.assembly.entries].index("path.radius")
    P_other = np.vstack([P, P[-1:]])
    P_other[-1, radius] *= 1.5  # one more run, on another circle: no table
    alone = batch.reductions(np.vstack([poses, poses[-1:]]), P_other, n_points, windows)
    return shared, alone


def test_a_shared_path_is_tabulated_and_changes_nothing_but_rounding(rng):
    scenario = wmrgen.load_scenario("scenarios/circle_proposed.toml").with_values(
        {"time.t_end": 12.0})
    shared, alone = _calls(scenario.structure, scenario, rng)
    for name, values in shared.items():
        np.testing.assert_allclose(values, alone[name][:N_RUNS], rtol=TABLES_RTOL, atol=TABLES_ATOL,
                                   err_msg=name)
    assert alone["peak_v"][-1] != alone["peak_v"][-2]  # the other circle is another run


def test_zoh_has_no_tables():
    zoh = wmrgen.load_scenario("scenarios/circle_proposed_zoh.toml").structure
    continuous = wmrgen.load_scenario("scenarios/circle_proposed.toml").structure
    assert "TG[" not in batch_source(batch_functions(zoh), batch_data(zoh))
    assert "TG[" in batch_source(batch_functions(continuous), batch_data(continuous))
