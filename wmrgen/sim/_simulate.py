"""Run a scenario through the generated C of its structure: the run's loop and its judge.

The horizon of n_steps + 1 grid points is covered block by block
(:data:`BLOCK_POINTS` points at most), one call of the library's C loop per
block (:meth:`~wmrgen.codegen.Library.run_block`) writing its signals straight
into it. Parameters are passed once per call, never per step. The
metrics and the status of the run are kept as the blocks go by (in the
library's C, :class:`CompiledJudge`; on the VM the
:class:`~wmrgen._metrics.Tracker`), so a streamed run of any length is judged
like a short one.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .._arguments import whole_number
from .._metrics import DIVERGENCE_REASONS, Divergence, Tracker, as_figures, figures, statuses
from ..errors import ArgumentError, ArgumentTypeError, SimulationDiverged
from ..codegen import Library, load_library
from ..codegen._simulate_loop import RUN_STATE
from ..model import DT, GAIN, T_END
from ..scenario import Scenario
from ._reference_check import check_reference, reference_cause

#: Grid points simulated per block: 100 000 x 19 signals x 8 bytes = 15 MB.
BLOCK_POINTS = 100_000
#: |lambda dt| beyond which classical RK4 is unstable on the negative real axis.
RK4_STABILITY = 2.785293563405282
#: rate x dt beyond which a feedback held over the step (zoh) is unstable, as forward Euler.
HELD_STABILITY = 2.0


@dataclass(frozen=True)
class SimulationResult:
    """Signals of one run at the kept grid points, named like the CSV columns.

    ``result.t``, ``result.e_D`` ... are 1-D arrays; ``signals`` is the
    (n_points, n_signals) array in ``names`` order (every ``every``-th grid
    point from t = 0). ``metrics`` and ``status`` are computed from every grid
    point; ``divergence`` says where a diverged run left its bounds.
    """

    scenario: Scenario
    signals: np.ndarray
    backend: str
    metrics: dict = field(default_factory=dict)
    status: str = "ok"
    divergence: Divergence | None = None
    every: int = 1

    @property
    def names(self) -> tuple[str, ...]:
        return self.scenario.assembly.signal_names

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            index = self.names.index(name)
        except ValueError:
            raise AttributeError(f"SimulationResult has no signal {name!r} "
                                 f"(signals: {', '.join(self.names)})") from None
        return self.signals[:, index]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self.signals[:, i] for i, name in enumerate(self.names)}

    def plot(self, with_name: bool = False) -> dict:
        """The run's figures by file stem, as ``wmrgen plot`` draws them (a dict of
        matplotlib Figures: control, errors, trajectory, ndob_D, ndob_L), titled with
        the scenario's description (and its name, ``with_name``). Built with
        matplotlib's object API: no pyplot, no backend switch. A notebook shows the
        dict (every figure) and each figure by itself, no ``%matplotlib`` needed."""
        from ..plots import run_figures, run_title

        s = self.scenario
        return run_figures(self.as_dict(), run_title(s.name, s.description, with_name),
                           signals=s.assembly.signals)

    def animate(self, fps: float = 10.0, speed: float = 2.0, duration: float | None = None):
        """The run as an animation a notebook plays (an InlineAnimation: HTML with
        matplotlib's JavaScript player, no ffmpeg; ``.save("a.html")`` writes it), at
        ``fps`` frames per second, ``speed`` times real time or ``duration`` seconds long."""
        from ..plots import animation_html, run_title

        s = self.scenario
        return animation_html(self.as_dict(), fps, offset=float(s["robot.r"]),
                              title=run_title(s.name, s.description, False), speed=speed,
                              duration=duration)

    def to_pandas(self):
        """The kept samples as a pandas DataFrame, one column per signal (t first);
        needs the extra ``wmrgen[pandas]``."""
        from ._tables import pandas

        return pandas().DataFrame(self.as_dict())


def foreseen_instabilities(scenario: Scenario) -> list[str]:
    """A warning (at most one line), before any run, where the step is past what the
    integration tolerates.

    Every runtime rate of the structure (a parameter in 1/s) times dt is checked:
    against RK4's stability limit in ``continuous`` mode, and against the limit
    of a feedback held over the step in ``zoh`` mode (the observer is exact there).
    """
    a = scenario.assembly
    windup = windup_warning(scenario)
    dt, mode = scenario[DT], a.structure.control
    limit = RK4_STABILITY if mode == "continuous" else HELD_STABILITY
    over = [(p, scenario[p] * dt) for p in a.parameters
            if p.unit == "1/s" and not (mode == "zoh" and p is GAIN) and scenario[p] * dt > limit]
    if not over:
        return windup
    what = ("RK4's stability limit" if mode == "continuous"
            else "the limit of a feedback held over the step")
    products = ", ".join(f"{p.key} x {DT.key} = {x:.3g}" for p, x in over)
    hint = " or use time.control = \"zoh\"" if any(p is GAIN for p, _ in over) else ""
    return [f"scenario {scenario.name!r}: {products} exceed{'s' if len(over) == 1 else ''} "
            f"{limit:.3g}, {what}: expect the run to diverge; lower {DT.key}{hint}", *windup]


def require_extras(scenario: Scenario) -> None:
    """Before anything is said or built: the optional package a plant needs (MuJoCo),
    or one line naming the extra to install."""
    if scenario.assembly.plant.external:
        from ._mujoco import import_mujoco
        import_mujoco()


def windup_warning(scenario: Scenario) -> list[str]:
    """One line where the composite compensation can wind up: C > 1 on a plant that lags.

    The observer reads the commanded u, so the part of it the robot does not achieve
    (a fraction 1 - alpha) is booked as slip, and the compensation feeds C (1 - alpha)
    of it back: a loop gain above 1 while alpha < 1 - 1/C (the real-plants study).
    The bounded estimate (observer.bounded) caps what it feeds back.
    """
    a = scenario.assembly
    if (a.composite is None or a.plant.name == "kinematic" or a.observer.bounded
            or a.structure.observer_input == "achieved"):
        return []
    gain = max(scenario["observer.C"])
    if gain <= 1:
        return []
    return [f"scenario {scenario.name!r}: observer.C = {gain:g} > 1 on the {a.plant.name} plant: "
            f"where the robot achieves less than {1 - 1 / gain:.0%} of its command, the "
            f"compensation's loop gain C (1 - alpha) exceeds 1 and the run can diverge; set "
            f"observer.bounded = true (and observer.d_max), or C <= 1"]


def signal_blocks(scenario: Scenario, library: Library, block: int = BLOCK_POINTS):
    """Yield (first grid index, signals (m, n_signals)) blocks covering the whole run."""
    p = np.ascontiguousarray(scenario.parameter_vector(), dtype=np.float64)
    n_points = scenario.n_steps + 1
    (X,) = library.function("initial_state")(np.array(scenario.initial_pose), p)
    X = X.ravel()
    n_signals = len(scenario.assembly.signals)
    for start in range(0, n_points, block):
        length = min(block, n_points - start)
        signals = np.empty((length, n_signals))
        X = library.run_block(X, start, length, p, signals)
        yield start, signals


class RunBlocks:
    """The signal blocks of a run, :func:`signal_blocks`, or on a plant simulated outside
    the graphs (MuJoCo) its whole run; after them, ``reported`` says where that plant
    found the run unstable (None if it did not)."""

    def __init__(self, scenario: Scenario, library: Library):
        self.scenario, self.library = scenario, library
        self.reported: Divergence | None = None

    def __iter__(self):
        if not self.scenario.assembly.plant.external:
            yield from signal_blocks(self.scenario, self.library)
            return
        from ._mujoco import mujoco_signals
        signals, self.reported = mujoco_signals(self.scenario, self.library)
        yield 0, signals


def simulate(scenario: Scenario, library: Library | None = None, every: int = 1,
             allow_divergence: bool = False) -> SimulationResult:
    """Simulate ``scenario`` on the generated code of its structure.

    Keeps every ``every``-th grid point from t = 0 (metrics and status use all of
    them). A diverged run raises :class:`SimulationDiverged` carrying the result,
    unless ``allow_divergence``; a run that is past a foreseeable stability limit
    warns first.
    """
    if not isinstance(scenario, Scenario):
        raise ArgumentTypeError(f"simulate: scenario must be a wmrgen.Scenario, got "
                                f"{type(scenario).__name__}")
    whole_number(every, "every", where="simulate")
    require_extras(scenario)
    library = library or load_library(scenario)
    if library.structure != scenario.structure:
        reason = (f"the library is built for {library.structure.label}, the scenario needs "
                  f"{scenario.structure.label}")
        raise ArgumentError(f"simulate: {reason}", reason, "library")
    check_reference(scenario)
    for message in foreseen_instabilities(scenario):
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    judge = judge_for(scenario, library)
    kept = []
    blocks = RunBlocks(scenario, library)
    for start, signals in blocks:
        judge.update(start, signals)
        kept.append(signals[(-start) % every::every])
    signals = kept[0] if len(kept) == 1 else np.concatenate(kept)
    result = finish(scenario, signals, library.backend, judge, every, blocks.reported)
    if result.status == "diverged" and not allow_divergence:
        raise SimulationDiverged(divergence_message(result), result)
    return result


class CompiledJudge:
    """The Tracker's rule over one run in the library's C (wmrgen_reduce), block by block
    as the run is simulated; its :meth:`judged` is the Tracker's figures, status and
    divergence (tests/test_run_judge.py holds the two to the same results)."""

    def __init__(self, scenario: Scenario, library: Library):
        self.library, self.names = library, scenario.assembly.signal_names
        self.n_points = scenario.n_steps + 1
        self.tracker = Tracker(scenario[T_END])
        self.windows = self.tracker.windows(scenario[DT], self.n_points)
        self.state = np.zeros(len(RUN_STATE))

    def update(self, start: int, signals: np.ndarray) -> None:
        self.library.reduce_block(signals, start, self.windows, self.state)

    def judged(self):
        """(metric arrays, status, divergence or None)."""
        a = dict(zip(RUN_STATE, self.state))
        lost = np.array(a["diverged"] > 0)
        state = self.tracker.state_from({k: np.array(v) for k, v in a.items()}, self.n_points,
                                        self.windows)
        divergence = None
        if a["diverged_at"] >= 0:
            signal = int(a["signal"])
            divergence = Divergence(float(a["t"]), self.names[signal] if signal >= 0
                                    else "position error", float(a["value"]),
                                    DIVERGENCE_REASONS[int(a["reason"])])
        return figures(state, lost), str(statuses(state, lost)[()]), divergence


class NumpyJudge:
    """The Tracker over one run's blocks, as :class:`CompiledJudge` takes them: for the
    VM's runs and a plant simulated outside the graphs."""

    def __init__(self, scenario: Scenario):
        self.tracker, self.names = Tracker(scenario[T_END]), scenario.assembly.signal_names

    def update(self, start: int, signals: np.ndarray) -> None:
        self.tracker.update({name: signals[:, i] for i, name in enumerate(self.names)},
                            signals)

    def judged(self):
        """(metric arrays, status, divergence or None)."""
        return _tracker_judged(self.tracker)


def _tracker_judged(tracker: Tracker):
    return tracker.metric_arrays(), str(tracker.statuses()[()]), tracker.divergences()


def judge_for(scenario: Scenario, library: Library):
    """The judge of one run of ``scenario`` on ``library``: in its C where it is compiled
    with its graphs, the Tracker in numpy otherwise."""
    if library.backend == "compiled" and not scenario.assembly.plant.external:
        return CompiledJudge(scenario, library)
    return NumpyJudge(scenario)


def finish(scenario, signals, backend, judge, every: int,
           reported: Divergence | None = None) -> SimulationResult:
    """The result of a judged run (a Tracker, or a judge of :func:`judge_for`); ``reported`` is
    where the plant itself found the run unstable (MuJoCo), unless the signals left
    their bounds first."""
    metrics, status, divergence = judged(judge, reported)
    return SimulationResult(scenario, signals, backend, metrics, status, divergence, every)


def judged(judge, reported: Divergence | None = None):
    """(metrics, status, divergence) of one judged run (a Tracker, or a judge of
    :func:`judge_for`); ``reported`` is where the plant itself found the run
    unstable (MuJoCo), unless the signals left their bounds first."""
    arrays, status, divergence = (_tracker_judged(judge) if isinstance(judge, Tracker)
                                  else judge.judged())
    metrics = as_figures(arrays)
    if reported is not None and (divergence is None or reported.t <= divergence.t):
        status, divergence = "diverged", reported
        metrics = {k: None for k in metrics}
    return metrics, status, divergence


def divergence_message(result: SimulationResult) -> str:
    """Where the run diverged, and why: the path where its reference is itself wrong
    just before (:func:`reference_cause`), else advice on the step and the gains."""
    cause = reference_cause(result.scenario, result.divergence.t)
    advice = (f"the path caused it: its reference {cause}" if cause is not None
              else "try a smaller time.dt or check the gains")
    return (f"scenario {result.scenario.name!r}: the run diverged "
            f"{result.divergence.text()}; {advice}")
