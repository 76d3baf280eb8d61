"""The FMUs against a master that breaks the FMI 2.0 calling sequence (section 4.2.4):
calls in a state that does not allow them, bad arguments (non-finite or non-positive
steps, undeclared value references, NULL arrays, non-finite values), a NULL or freed
instance. Each is refused with fmi2Error and a logged reason naming the call, changes
nothing (the legal run that follows equals a clean instance's, to the bit), and never
crashes the process; the legal sequence and fmi2Reset still give the simulator's run.
The binaries are called through ctypes (fmi2_slave), the calls that crashed before in
a subprocess."""

from __future__ import annotations

import ctypes
import json
import math
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import wmrgen
from fmi2_slave import ERROR, OK, Slave, load
from test_fmu import FMU_ATOL, _zoh
from tiers import exhaustive
from wmrgen.codegen._export import STRICT_FLAGS
from wmrgen.codegen._fmu import export_fmu

TESTS = Path(__file__).resolve().parent
#: A refused call changed nothing: the run after it is the clean instance's run, the
#: same operations on the same state, so equal to the last bit.
SAME_RUN_ATOL = 0.0
#: Steps of the legal runs that the refusals interleave: enough for the observer's
#: estimate to move off its start, short enough for the fast tier.
STEPS = 20
SCENARIO = _zoh("circle_proposed")
DT = SCENARIO.dt
#: The FMUs most tests run: the paper's controller and its closed loop.
KINDS = ["controller", "loop"]


@dataclass(frozen=True)
class _Binary:
    """An exported FMU's binary and what its modelDescription.xml declares."""
    kind: str
    path: Path
    guid: str
    vr: dict[str, int]         # name -> value reference
    causality: dict[str, str]  # name -> causality

    def names(self, causality: str) -> list[str]:
        return [n for n, c in self.causality.items() if c == causality]

    def undeclared(self) -> int:
        """The first value reference below the last declared one that none has."""
        return min(set(range(max(self.vr.values()))) - set(self.vr.values()))


def _binary(fmu: Path, kind: str, folder: Path) -> _Binary:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    root = ET.parse(folder / "modelDescription.xml").getroot()
    variables = list(root.iter("ScalarVariable"))
    (library,) = (folder / "binaries").rglob("*.so")
    return _Binary(kind, library, root.get("guid"),
                   {v.get("name"): int(v.get("valueReference")) for v in variables},
                   {v.get("name"): v.get("causality") for v in variables})


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, _Binary]:
    """The controller, closed-loop and plant FMUs of the paper's circle."""
    root = tmp_path_factory.mktemp("sequence")
    return {kind: _binary(export_fmu(SCENARIO, root / f"{kind}.fmu", closed_loop=kind == "loop",
                                     plant=kind == "plant"), kind, root / kind)
            for kind in ("controller", "loop", "plant")}


@pytest.fixture(scope="module")
def run():
    """wmrgen sim of the scenario the FMUs were exported from."""
    return wmrgen.simulate(SCENARIO)


def _slave(binary: _Binary, name: str = "slave") -> Slave:
    return Slave(load(str(binary.path)), binary.guid, name)


def _outputs(slave: Slave, binary: _Binary) -> list[float]:
    status, values = slave.get([binary.vr[n] for n in binary.names("output")])
    assert status == OK, slave.log
    return values


def _reaches(slave: Slave, state: str) -> None:
    """Legal calls from instantiated to ``state`` (terminated: after one step)."""
    path = {"instantiated": [], "initializationMode": [slave.setup, slave.enter],
            "stepComplete": [slave.setup, slave.enter, slave.exit],
            "terminated": [slave.setup, slave.enter, slave.exit, lambda: slave.step(0.0, DT),
                           slave.terminate]}[state]
    for call in path:
        assert call() == OK, slave.log


def _finishes(slave: Slave, binary: _Binary, state: str) -> list[list[float]]:
    """Legal calls from ``state`` on to STEPS steps done (from terminated: none), and the
    outputs at each communication point."""
    for call in {"instantiated": [slave.setup, slave.enter, slave.exit],
                 "initializationMode": [slave.exit]}.get(state, []):
        assert call() == OK, slave.log
    rows = []
    for k in range(STEPS if state != "terminated" else 0):
        rows.append(_outputs(slave, binary))
        assert slave.step(k * DT, DT) == OK, slave.log
    rows.append(_outputs(slave, binary))
    return rows


def _clean(binary: _Binary, state: str) -> list[list[float]]:
    """The outputs of :func:`_finishes` on an instance that took only legal calls."""
    slave = _slave(binary, "clean")
    _reaches(slave, state)
    rows = _finishes(slave, binary, state)
    slave.free()
    return rows


def _refused(slave: Slave, status: int, *words: str) -> None:
    """The call returned fmi2Error and the last message, an error, has ``words``."""
    assert status == ERROR, slave.log
    assert slave.log and slave.log[-1][0] == ERROR, slave.log
    for word in words:
        assert word in slave.log[-1][1], (word, slave.log[-1])


# -- the legal sequence ----------------------------------------------------------------------


def test_the_legal_sequence_and_a_reset_one_give_the_simulators_run(fmus, run):
    binary = fmus["loop"]
    slave = _slave(binary)
    names = binary.names("output")
    runs = []
    for _ in range(2):  # a run, fmi2Reset, the same run again
        _reaches(slave, "stepComplete")
        runs.append(np.array(_finishes(slave, binary, "stepComplete")))
        assert slave.terminate() == OK and slave.reset() == OK, slave.log
    slave.free()
    expected = np.column_stack([getattr(run, n)[:STEPS + 1] for n in names])
    np.testing.assert_allclose(runs[0], expected, rtol=0, atol=FMU_ATOL)
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=SAME_RUN_ATOL)


def test_the_controller_fed_the_simulators_poses_gives_its_commands(fmus, run):
    binary = fmus["controller"]
    slave = _slave(binary)
    _reaches(slave, "initializationMode")
    pose = [binary.vr[n] for n in ("x", "y", "theta")]
    commands = [binary.vr[n] for n in ("v", "w")]
    rows = []
    for k in range(STEPS + 1):
        assert slave.set(pose, [run.x[k], run.y[k], run.theta[k]]) == OK, slave.log
        if k == 0:
            assert slave.exit() == OK, slave.log
        status, values = slave.get(commands)
        rows.append(values)
        assert status == OK and slave.step(k * DT, DT) == OK, slave.log
    slave.free()
    np.testing.assert_allclose(rows, np.column_stack([run.v, run.w])[:STEPS + 1], rtol=0,
                               atol=FMU_ATOL)


@pytest.mark.parametrize("state", ["instantiated", "initializationMode", "stepComplete",
                                   "terminated"])
@pytest.mark.parametrize("kind", ["controller", "loop", "plant"])
def test_a_reset_from_any_state_starts_over_as_a_new_instance(fmus, kind, state):
    """The inputs set before fmi2Reset are gone too: the plant's command was kept."""
    binary = fmus[kind]
    slave = _slave(binary)
    _reaches(slave, state)
    inputs = [binary.vr[n] for n in binary.names("input")]
    if state != "terminated":
        assert slave.set(inputs, [0.5] * len(inputs)) == OK, slave.log
    assert slave.reset() == OK, slave.log
    got = _finishes(slave, binary, "instantiated")
    slave.free()
    np.testing.assert_allclose(got, _clean(binary, "instantiated"), rtol=0, atol=SAME_RUN_ATOL)


# -- the state machine -----------------------------------------------------------------------

#: The calls and the states of FMI 2.0 section 4.2.4 (co-simulation) each is allowed in,
#: of those an instance takes here (the test's own statement of the standard's table).
ALLOWED = {"fmi2SetupExperiment": {"instantiated"},
           "fmi2EnterInitializationMode": {"instantiated"},
           "fmi2ExitInitializationMode": {"initializationMode"},
           "fmi2DoStep": {"stepComplete"},
           "fmi2Terminate": {"stepComplete"},
           "fmi2GetReal": {"initializationMode", "stepComplete", "terminated"},
           "fmi2SetReal": {"instantiated", "initializationMode", "stepComplete"}}
STATES = ("instantiated", "initializationMode", "stepComplete", "terminated")
OUT_OF_SEQUENCE = [pytest.param(call, state, id=f"{call}-{state}") for call, allowed in
                   ALLOWED.items() for state in STATES if state not in allowed]


def _make(slave: Slave, binary: _Binary, call: str) -> int:
    """``call`` with legal arguments: what the state alone decides."""
    if call == "fmi2DoStep":
        return slave.step(0.0, DT)
    if call == "fmi2SetupExperiment":
        return slave.setup()
    if call in ("fmi2GetReal", "fmi2SetReal"):
        vr = [binary.vr["robot.r"]]
        return slave.get(vr)[0] if call == "fmi2GetReal" else slave.set(vr, [0.3])
    return slave.call(call)


@pytest.mark.parametrize("call, state", OUT_OF_SEQUENCE)
@pytest.mark.parametrize("kind", KINDS)
def test_a_call_out_of_sequence_is_refused_and_changes_nothing(fmus, kind, call, state):
    binary = fmus[kind]
    slave = _slave(binary)
    _reaches(slave, state)
    _refused(slave, _make(slave, binary, call), f"{call}: not allowed in state {state}")
    got = _finishes(slave, binary, state)
    slave.free()
    np.testing.assert_allclose(got, _clean(binary, state), rtol=0, atol=SAME_RUN_ATOL)


@pytest.mark.parametrize("call, state", [pytest.param(call, state, id=f"{call}-{state}")
                                         for call, allowed in ALLOWED.items()
                                         for state in sorted(allowed)])
def test_a_call_in_sequence_is_taken(fmus, call, state):
    slave = _slave(fmus["loop"])
    _reaches(slave, state)
    assert _make(slave, fmus["loop"], call) == OK, slave.log
    slave.free()


# -- the arguments ---------------------------------------------------------------------------

#: fmi2DoStep's (t, h) a step refuses, and what the reason names.
BAD_STEPS = {"nan-t": (math.nan, DT, "t = nan"), "inf-t": (math.inf, DT, "t = inf"),
             "nan-h": (0.0, math.nan, "h = nan"), "inf-h": (0.0, math.inf, "h = inf"),
             "minus-inf-h": (0.0, -math.inf, "h = -inf"), "negative-h": (0.0, -DT, f"h = {-DT:g}"),
             "zero-h": (0.0, 0.0, "h = 0 "), "huge-h": (0.0, 1e300, "2^53"),
             "skipped-t": (5 * DT, DT, "does not start where the last one ended")}


@pytest.mark.parametrize("t, h, reason", list(BAD_STEPS.values()), ids=list(BAD_STEPS))
@pytest.mark.parametrize("kind", KINDS)
def test_a_step_of_a_bad_time_or_size_is_refused_and_changes_nothing(fmus, kind, t, h, reason):
    binary = fmus[kind]
    slave = _slave(binary)
    _reaches(slave, "stepComplete")
    _refused(slave, slave.step(t, h), "fmi2DoStep", reason)
    got = _finishes(slave, binary, "stepComplete")
    slave.free()
    np.testing.assert_allclose(got, _clean(binary, "stepComplete"), rtol=0, atol=SAME_RUN_ATOL)


def test_a_step_past_the_stop_time_is_refused(fmus):
    slave = _slave(fmus["loop"])
    assert slave.setup(stop=2 * DT) == OK and slave.enter() == OK and slave.exit() == OK
    assert slave.step(0.0, 2 * DT) == OK, slave.log
    _refused(slave, slave.step(2 * DT, DT), "fmi2DoStep", "past the stop time")
    _refused(slave, slave.setup(stop=math.nan), "fmi2SetupExperiment: not allowed")
    slave.free()
    other = _slave(fmus["loop"])
    _refused(other, other.setup(stop=math.nan), "fmi2SetupExperiment", "stop time nan")
    _refused(other, other.setup(stop=-1.0), "fmi2SetupExperiment", "stop time -1")
    other.free()


def test_debug_logging_takes_the_declared_category_only(fmus):
    slave = _slave(fmus["loop"])
    categories = lambda *names: (ctypes.c_char_p * len(names))(*names)
    assert slave.call("fmi2SetDebugLogging", 1, 1, categories(b"logStatusError")) == OK
    _refused(slave, slave.call("fmi2SetDebugLogging", 1, 2, categories(b"logStatusError",
                                                                       b"logAll")),
             "fmi2SetDebugLogging", "no log category logAll")
    slave.free()


@pytest.mark.parametrize("which", ["gap", "one past the last", "huge"])
@pytest.mark.parametrize("kind", ["controller", "loop", "plant"])
def test_an_undeclared_value_reference_is_refused_and_changes_nothing(fmus, kind, which):
    """A gap: the initial pose's references of the controller, the inputs' of the closed
    loop, a parameter the plant does not declare; the others past every variable."""
    binary = fmus[kind]
    vr = {"gap": binary.undeclared(), "one past the last": max(binary.vr.values()) + 1,
          "huge": 2**32 - 1}[which]
    slave = _slave(binary)
    _reaches(slave, "stepComplete")
    first = binary.vr[binary.names("parameter")[0]]
    before = slave.get([first])[1]
    reason = f"no variable has value reference {vr}"
    _refused(slave, slave.get([first, vr])[0], "fmi2GetReal", reason)
    _refused(slave, slave.set([first, vr], [before[0] * 2, 0.0]), "fmi2SetReal", reason)
    assert slave.get([first]) == (OK, before)
    got = _finishes(slave, binary, "stepComplete")
    slave.free()
    np.testing.assert_allclose(got, _clean(binary, "stepComplete"), rtol=0, atol=SAME_RUN_ATOL)


#: What fmi2SetReal refuses: (state, variable, value, what the reason says).
BAD_SETS = {"nan-tunable": ("stepComplete", "gains.kD", math.nan, "gains.kD = nan rejected"),
            "inf-tunable": ("initializationMode", "gains.kD", math.inf, "gains.kD = inf rejected"),
            "minus-inf-fixed": ("instantiated", "time.dt", -math.inf, "time.dt = -inf rejected"),
            "nan-initial-pose": ("instantiated", "robot.initial_pose[0]", math.nan,
                                 "robot.initial_pose[0] = nan rejected"),
            "fixed-after-initialization": ("stepComplete", "time.dt", 0.02,
                                           "time.dt is a fixed parameter"),
            "initial-pose-after-initialization": ("stepComplete", "robot.initial_pose[1]", 1.0,
                                                  "cannot be set in state stepComplete"),
            "output": ("stepComplete", "v", 1.0, "v is an output")}


@pytest.mark.parametrize("state, name, value, reason", list(BAD_SETS.values()), ids=list(BAD_SETS))
def test_a_value_that_cannot_be_set_is_refused_and_changes_nothing(fmus, state, name, value,
                                                                   reason):
    binary = fmus["loop"]
    slave = _slave(binary)
    _reaches(slave, state)
    _refused(slave, slave.set([binary.vr[name]], [value]), "fmi2SetReal", reason)
    got = _finishes(slave, binary, state)
    slave.free()
    np.testing.assert_allclose(got, _clean(binary, state), rtol=0, atol=SAME_RUN_ATOL)


@pytest.mark.parametrize("kind", KINDS)
def test_refused_calls_between_legal_steps_leave_the_run_unchanged(fmus, kind):
    """Every kind of refusal before each step of one instance, none on another."""
    binary = fmus[kind]
    hit, clean = _slave(binary, "hit"), _slave(binary, "clean")
    for slave in (hit, clean):
        _reaches(slave, "stepComplete")
    parameter = binary.vr["gains.kD"]
    for k in range(STEPS):
        refusals = [hit.step(math.nan, DT), hit.step(k * DT, math.inf), hit.step(k * DT, 0.0),
                    hit.exit(), hit.enter(), hit.setup(), hit.set([parameter], [math.nan]),
                    hit.set([max(binary.vr.values()) + 1], [0.0]), hit.get([2**32 - 1])[0],
                    hit.set([binary.vr["time.dt"]], [2 * DT])]
        assert refusals == [ERROR] * len(refusals), hit.log[-len(refusals):]
        assert _outputs(hit, binary) == _outputs(clean, binary), k
        assert hit.step(k * DT, DT) == OK and clean.step(k * DT, DT) == OK, hit.log
    assert len(hit.log) == STEPS * len(refusals) and not clean.log
    for slave in (hit, clean):
        slave.free()


# -- what could crash: in a subprocess -------------------------------------------------------

def _in_subprocess(binary: _Binary, code: str) -> subprocess.CompletedProcess:
    """``code`` run in a new Python with ``slave``, a Slave of ``binary``, in scope: a
    crash is its exit status, not pytest's."""
    prelude = (f"import sys, json\nsys.path.insert(0, {str(TESTS)!r})\n"
               "from fmi2_slave import *\n"
               f"slave = Slave(load({str(binary.path)!r}), {binary.guid!r})\n")
    return subprocess.run([sys.executable, "-c", prelude + code], capture_output=True,
                          text=True, timeout=60)


def _statuses(completed: subprocess.CompletedProcess) -> dict:
    assert completed.returncode == 0, (completed.returncode, completed.stderr[-2000:])
    return json.loads(completed.stdout.splitlines()[-1])


NULL_COMPONENT = """
calls = {"fmi2DoStep": (0.0, 0.01, 1), "fmi2GetReal": (references([0]), 1, reals([0.0])),
         "fmi2SetReal": (references([0]), 1, reals([0.3])), "fmi2Terminate": (),
         "fmi2Reset": (), "fmi2EnterInitializationMode": (), "fmi2ExitInitializationMode": (),
         "fmi2SetupExperiment": (0, 0.0, 0.0, 0, 0.0), "fmi2SetDebugLogging": (1, 0, None),
         "fmi2GetInteger": (None, 0, None), "fmi2GetFMUstate": (None,)}
got = {name: slave.call(name, *arguments, component=None) for name, arguments in calls.items()}
slave.call("fmi2FreeInstance", component=None)
got["fmi2FreeInstance"] = None
got["then the instance"] = slave.setup()
print(json.dumps(got))
"""


@pytest.mark.parametrize("kind", KINDS)
def test_a_null_component_is_refused_without_a_crash(fmus, kind):
    got = _statuses(_in_subprocess(fmus[kind], NULL_COMPONENT))
    assert got.pop("fmi2FreeInstance") is None and got.pop("then the instance") == OK
    assert got == dict.fromkeys(got, ERROR) and len(got) == 11


NULL_ARRAYS = """
assert slave.setup() == 0 and slave.enter() == 0 and slave.exit() == 0
one, value = references([0]), reals([0.3])
got = [slave.call("fmi2GetReal", None, 1, value), slave.call("fmi2GetReal", one, 1, None),
       slave.call("fmi2SetReal", None, 1, value), slave.call("fmi2SetReal", one, 1, None),
       slave.call("fmi2SetDebugLogging", 1, 1, None),
       slave.call("fmi2GetReal", None, 0, None), slave.call("fmi2SetReal", None, 0, None)]
print(json.dumps({"statuses": got, "log": [m for _, m in slave.log]}))
"""


@pytest.mark.parametrize("kind", KINDS)
def test_a_null_array_with_values_to_move_is_refused_without_a_crash(fmus, kind):
    got = _statuses(_in_subprocess(fmus[kind], NULL_ARRAYS))
    assert got["statuses"] == [ERROR] * 5 + [OK] * 2, got
    expected = ["fmi2GetReal: vr is NULL", "fmi2GetReal: value is NULL", "fmi2SetReal: vr is NULL",
                "fmi2SetReal: value is NULL", "fmi2SetDebugLogging: categories is NULL"]
    assert [m.split(" with")[0] for m in got["log"]] == expected, got["log"]


FREED_TWICE = """
assert slave.setup() == 0 and slave.enter() == 0 and slave.exit() == 0
slave.free()
slave.free()
print(json.dumps({"step after free": slave.step(0.0, 0.01)}))
"""


@pytest.mark.parametrize("kind", KINDS)
def test_freeing_an_instance_twice_does_not_abort(fmus, kind):
    """The freed instance's cleared tag: the second fmi2FreeInstance and a step after it
    are refused (without a message: the logger was the instance's)."""
    assert _statuses(_in_subprocess(fmus[kind], FREED_TWICE)) == {"step after free": ERROR}


# -- the C -----------------------------------------------------------------------------------

@pytest.mark.parametrize("compiler, kind", exhaustive(
    {f"{cc}-{kind}": (cc, kind) for cc in ("gcc", "clang") for kind in ("controller", "loop",
                                                                         "plant")},
    fast={"gcc-controller", "gcc-loop", "gcc-plant"}, unpack=True))
def test_the_fmu_c_compiles_without_a_warning_under_the_strict_flags(fmus, compiler, kind):
    if shutil.which(compiler) is None:
        pytest.skip(f"{compiler} is not on PATH")
    sources = fmus[kind].path.parents[2] / "sources"
    completed = subprocess.run([compiler, "-O2", *STRICT_FLAGS, "-c", "-I", str(sources),
                                str(sources / "fmu.c"), "-o", "/dev/null"],
                               capture_output=True, text=True)
    assert completed.returncode == 0 and not completed.stderr, completed.stderr[-3000:]
