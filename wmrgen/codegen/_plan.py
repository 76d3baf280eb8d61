"""The export plan: one description of what ``export-c`` and ``export-fmu`` write.

:func:`export_plan` makes it once per export, and every file is rendered from
it: the assembly of the scenario's structure run as the sampled controller
(``zoh``), the parameter struct (its entries and the scenario's values), the
parameter checks in the order ``wmr_params_check`` reports them, the CasADi
functions whose C is generated (their flags are those checks), and the
members of ``wmr_output``, derived from the signal declarations.

The parameter check is one flag per rule: every field finite, then the range
rule of each field that has one, then the constraints between runtime fields;
the C side maps the first failing flag to a distinct return code and the
offending field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca

from ..errors import ExportError
from ..model import DT, Assembly, Structure
from ..model import _closed_loop as loop
from ..model._normaliser import codegen_forms
from ..model._reference import path_derivatives, reference_from
from ..model._plant import DISTURBANCE_SCALE, R, disturbance
from ..model.plants._wheels import V_ACHIEVED, W_ACHIEVED
from ..scenario import Scenario
from ..spec import FINITE, Signal, elements

#: The stem of the CasADi-generated C of an export (``wmr_generated.c``, ``.h``).
GENERATED = "wmr_generated"
#: The results of wmr_controller in its output order: the control, the observer's
#: next state (kept in wmr_observer), then the members of wmr_output in their order
#: (``law``: each of the law's own signals, one scalar member each).
CONTROLLER_RESULTS = ("u", "z_next", "d_hat", "e", "law", "ref")
#: Vector sources whose elements are scalar members of wmr_output of their own
#: (``out.v``, ``out.w``), not one array.
SPLIT = ("u",)
#: Sources the example and the closed-loop FMU take from the plant side, with the
#: C array holding each there (the pose, the slip); time is ``t``. The plant's own
#: signals are read from ``plant_values``, in the order of ``Export.plant_signals``.
PLANT_SIDE = ("t", "pose", "d")


#: The points whose pose an exported controller can read: point C itself (the paper's
#: pose, ``robot.r`` ahead of the axle midpoint), or the axle midpoint, which the
#: controller converts to point C with robot.r (what odometry gives). Values: the
#: text that headers, READMEs and the FMU's descriptions say of the pose.
POSES = {"c": "the pose of point C (robot.r ahead of the axle midpoint, on the heading)",
         "axle": "the pose of the axle midpoint (the midpoint between the wheels, what "
                 "odometry gives); the controller moves it robot.r ahead to point C"}


#: Where an exported controller's reference comes from: the scenario's path, compiled
#: in, or an input of every sample (a planner's): the position p_d [m] with its first
#: two time derivatives [m/s, m/s^2], (x_d, y_d, x_d', y_d', x_d'', y_d''), from which
#: the controller derives theta_d, v_r and w_r exactly as from a compiled path (R4;
#: a planner gives these, not headings and curvatures). Values: what the docs say.
REFERENCES = {"path": "the scenario's path, compiled in",
              "external": "an input of every sample: ref = (x_d, y_d [m], x_d', y_d' [m/s], "
                          "x_d'', y_d'' [m/s^2]), the planner's position and its first two "
                          "time derivatives (the speed |p_d'| must not vanish)"}
#: The external reference's values, in ``ref`` order (the FMU's input names).
REFERENCE_INPUTS = (("planner.x", "m", "x_d"), ("planner.y", "m", "y_d"),
                    ("planner.vx", "m/s", "x_d'"), ("planner.vy", "m/s", "y_d'"),
                    ("planner.ax", "m/s^2", "x_d''"), ("planner.ay", "m/s^2", "y_d''"))


def point_c(pose, r):
    """Point C's pose from the axle midpoint's: robot.r ahead on the heading."""
    return ca.vertcat(pose[0] + r * ca.cos(pose[2]), pose[1] + r * ca.sin(pose[2]), pose[2])


def export_structure(scenario: Scenario) -> Structure:
    """The scenario's structure run as a sampled controller."""
    return dataclasses.replace(scenario.structure, control="zoh")


@dataclass(frozen=True)
class Check:
    """One flag of the exported ``wmr_params_valid``: 1 when the rule holds.

    A failure makes ``wmr_params_check`` return ``code`` (a ``WMR_ERR_PARAM_*``
    name of wmr.h) with ``field``, the index of the offending struct field.
    """

    code: str
    field: int
    text: str  # the rule as the README and the C comment show it
    flag: ca.SX


@dataclass(frozen=True)
class Member:
    """One member of ``wmr_output``: a scalar signal, or the elements of one vector
    source as an array (``double e[3]``)."""

    name: str
    signals: tuple[Signal, ...]
    array: bool

    @property
    def declarator(self) -> str:
        return f"{self.name}[{len(self.signals)}]" if self.array else self.name


@dataclass(frozen=True)
class Export:
    """Everything an export is rendered from (see the module docstring)."""

    scenario: Scenario
    assembly: Assembly  # of export_structure(scenario)
    defaults: tuple[float, ...]
    checks: tuple[Check, ...]
    functions: tuple[ca.Function, ...]
    members: tuple[Member, ...]
    #: the point whose pose the controller reads: :data:`POSES`
    pose: str = "c"
    #: where the reference comes from: :data:`REFERENCES`
    reference: str = "path"

    @property
    def entries(self):
        return self.assembly.entries

    @property
    def signals(self) -> tuple[Signal, ...]:
        """The recorded signals in CSV column order (``wmrgen sim``'s columns)."""
        return self.assembly.signals

    @property
    def plant_signals(self) -> tuple[Signal, ...]:
        """The plant's own recorded signals (wheel speeds ...), in ``plant_values`` order."""
        return self.assembly.plant.signals

    @property
    def outputs(self) -> tuple[Signal, ...]:
        """The signals of wmr_output, in member order."""
        return tuple(s for m in self.members for s in m.signals)

    def function(self, name: str) -> ca.Function:
        return next(f for f in self.functions if f.name() == name)

    def member(self, signal: Signal) -> str:
        """The C of ``signal`` inside a wmr_output: ``v``, ``d_hat[0]``, ``e_D_norm``."""
        if signal.source in ("law", *SPLIT):
            return signal.name
        return f"{signal.source}[{signal.index}]"

    def c_value(self, signal: Signal, output: str, pose: str) -> str:
        """The C expression of ``signal`` where the controller's results are in the
        wmr_output ``output`` and the plant's pose in the array ``pose`` (time in
        ``t``, the slip in ``d``)."""
        if signal.source == "t":
            return "t"
        if signal.source == "plant":
            return f"plant_values[{self.plant_signals.index(signal)}]"
        if signal.source in PLANT_SIDE:
            return f"{pose if signal.source == 'pose' else signal.source}[{signal.index}]"
        return f"{output}.{self.member(signal)}"


def runtime_constraints(a) -> list:
    """The constraints of assembly ``a`` over runtime keys only (the exported C checks these)."""
    runtime = {p.key for p in a.parameters}
    return [k for k in a.constraints if all(key in runtime for key in k.keys)]


def constraint_field(a, constraint) -> int:
    """The struct field a failed constraint reports: the first field of its ``reported``
    key when that is a runtime key (it may be a structural switch), else of its first key."""
    runtime = {p.key for p in a.parameters}
    key = constraint.reported if constraint.reported in runtime else constraint.keys[0]
    return next(i for i, e in enumerate(a.entries) if e.parameter.key == key)


def param_checks(a, q: ca.SX) -> list[Check]:
    """The checks of the parameter vector ``q`` (length ``len(a.entries)``), in the order
    ``wmr_params_check`` reports them: every field finite, each field's range rule
    (a field whose rule is only finiteness has none), the constraints."""
    prm = a.values(q)
    entries = a.entries
    checks = [Check("WMR_ERR_PARAM_NOT_FINITE", i, f"{e.c_name} finite", ca.SX(FINITE.test(q[i])))
              for i, e in enumerate(entries)]
    checks += [Check("WMR_ERR_PARAM_RANGE", i, f"{e.c_name} {e.parameter.rule.text}",
                     ca.SX(e.parameter.rule.test(q[i])))
               for i, e in enumerate(entries) if e.parameter.rule is not FINITE]
    checks += [Check("WMR_ERR_PARAM_CONSTRAINT", constraint_field(a, k), k.text,
                     ca.SX(k.test(*(prm[key] for key in k.keys)))) for k in runtime_constraints(a)]
    return checks


def _members(a) -> tuple[Member, ...]:
    members = []
    for source in CONTROLLER_RESULTS:
        if source == "law" or source in SPLIT:
            chosen = law_signals(a) if source == "law" else elements(a.signals, source)
            members += [Member(s.name, (s,), False) for s in chosen]
        elif source != "z_next":  # the observer's state: no signal, no member
            members.append(Member(source, elements(a.signals, source), True))
    return tuple(members)


def law_signals(a) -> tuple[Signal, ...]:
    """The law's recorded signals, its states among them, in CSV column order."""
    return tuple(s for s in a.signals if s.source == "law")


def controller_state_size(a) -> int:
    """The exported controller's state (wmr_observer.z): the observer's, then the
    controller's own (the law's, then the command shaper's)."""
    return a.observer.n_states + len(a.controller_states)


def _functions(a, q: ca.SX, checks: list[Check], pose_kind: str = "c",
               reference_kind: str = "path") -> list[ca.Function]:
    """The exported CasADi functions (names are the C symbols, all prefixed wmr_). The
    controller's state z holds the observer's state, then the law's own states (which
    only wmr_step advances: the observer's update alone leaves them). The controller's
    functions read ``pose_kind``'s pose (:data:`POSES`); the example plant's, point C's."""
    prm = a.values(q)
    n_obs = a.observer.n_states
    t, measured, u = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("u", 2)
    pose = point_c(measured, prm[R]) if pose_kind == "axle" else measured
    z = ca.SX.sym("z", controller_state_size(a))
    z_obs, q_law = z[:n_obs], z[n_obs:]
    s = ca.SX.sym("s", len(a.plant.states))
    dt = prm[DT]
    d_hat = a.observer.estimate(z_obs, pose[0:2], prm, "zoh", dt)
    ref_in = ca.SX.sym("ref", len(REFERENCE_INPUTS))
    given = (reference_from(ref_in[0:2], ref_in[2:4], ref_in[4:6])
             if reference_kind == "external" else None)
    c = loop.control(a, t, pose, d_hat, prm, q_law if a.controller_states else None, given)
    q_next = loop.controller_state_next(a, c, dt)
    values = {"u": c["u"], "z_next": ca.vertcat(a.observer.update(z_obs, pose, c["u"], prm, dt),
                                                q_next),
              "d_hat": d_hat, "e": c["e"], "ref": c["ref"].vector()}
    names = [n for r in CONTROLLER_RESULTS
             for n in ([s.name for s in law_signals(a)] if r == "law" else [r])]
    results = [c["recorded"][n] if n not in values else values[n] for n in names]
    scale = prm[DISTURBANCE_SCALE] if a.structure.slip else 0.0
    achieved = loop.achieved_at(a, s, u, prm)
    plant_values = a.plant.recorded(s, u, achieved, prm)
    plant_pose = ca.SX.sym("pose", 3)  # the example plant's: point C's, whatever pose_kind
    dense = lambda xs: [ca.densify(x) for x in xs]
    return [
        (ca.Function("wmr_controller", [t, measured, z, ref_in, q], dense(results),
                     ["t", "pose", "z", "planner", "q"], names) if reference_kind == "external" else
         ca.Function("wmr_controller", [t, measured, z, q], dense(results),
                     ["t", "pose", "z", "q"], names)),
        ca.Function("wmr_path_sample", [t, q],
                    dense([ca.vertcat(*path_derivatives(a.path, t, prm))]), ["t", "q"],
                    ["ref"]),
        ca.Function("wmr_observer_init", [measured, q],
                    dense([ca.vertcat(a.observer.initial_state(pose[0:2], prm, "zoh", dt),
                                      loop.controller_initial_state(a, prm))]),
                    ["pose0", "q"], ["z0"]),
        ca.Function("wmr_observer_update", [z, measured, u, q],
                    dense([ca.vertcat(a.observer.update(z_obs, pose, u, prm, dt), q_law)]),
                    ["z", "pose", "u", "q"], ["z_next"]),
        ca.Function("wmr_reference", [t, q], dense([loop.reference(a.path, t, prm).vector()]),
                    ["t", "q"], ["ref"]),
        ca.Function("wmr_plant_init", [plant_pose, q], dense([a.plant.initial_state(prm)]),
                    ["pose0", "q"], ["s0"]),
        ca.Function("wmr_plant_step", [plant_pose, s, u, q],
                    dense(loop.held_plant_step(a, plant_pose, s, u, prm)),
                    ["pose", "s", "u", "q"], ["pose_next", "s_next"]),
        ca.Function("wmr_plant_achieved", [plant_pose, s, u, q],
                    dense([loop.held_plant_step(a, plant_pose, s, u, prm, with_mean=True)[2]]),
                    ["pose", "s", "u", "q"], ["u_mean"]),
        ca.Function("wmr_disturbance", [plant_pose, s, u, q],
                    dense([disturbance(plant_pose[2], achieved, scale)]), ["pose", "s", "u", "q"], ["d"]),
        ca.Function("wmr_plant_signals", [plant_pose, s, u, q],
                    dense([ca.vertcat(*(plant_values[sig.name] for sig in a.plant.signals))
                           if a.plant.signals else ca.SX(0, 1)]),
                    ["pose", "s", "u", "q"], ["values"]),
        ca.Function("wmr_params_valid", [q], dense([ca.vertcat(*(k.flag for k in checks))]),
                    ["q"], ["valid"]),
    ]


def measures_wheels(plant) -> bool:
    """The plant records the velocity its wheels achieve (what encoders measure)."""
    names = {signal.name for signal in plant.signals}
    return {V_ACHIEVED.name, W_ACHIEVED.name} <= names


def export_plan(scenario: Scenario, pose: str = "c", reference: str = "path") -> Export:
    """The plan of ``scenario``'s export, made once: see the module docstring. ``pose``:
    the point whose pose the controller reads (:data:`POSES`); ``reference``: where
    its reference comes from (:data:`REFERENCES`)."""
    if pose not in POSES:
        raise ExportError(f"--pose: {pose!r} is not one of {', '.join(POSES)}")
    if reference not in REFERENCES:
        raise ExportError(f"--reference: {reference!r} is not one of {', '.join(REFERENCES)}")
    a = scenario.assembly
    if a.structure.observer_input == "achieved" and not measures_wheels(a.plant):
        raise ExportError(f"{scenario.source}: observer.input: \"achieved\" needs the "
                          f"velocity the wheels achieved, and plant.kind = "
                          f"{scenario.structure.plant!r} measures no wheels (the actuated and "
                          "dynamic plants do); export with \"commanded\"")
    if a.plant.external or a.sensor.active:
        what = (f"plant.kind = {scenario.structure.plant!r}: the plant runs in MuJoCo, not in "
                "the exported C" if a.plant.external else
                "the sensor's noise and delay are not in the exported controller yet")
        raise ExportError(f"{scenario.source}: {what}; the exported controller does not depend "
                          "on the plant: export it with plant.kind = \"kinematic\" (and no "
                          "sensor.noise or sensor.delay)")
    a = export_structure(scenario).assemble()
    q = ca.SX.sym("q", len(a.entries))
    checks = param_checks(a, q)
    with codegen_forms():  # the forms the simulator's C computes, so the two agree
        functions = tuple(_functions(a, q, checks, pose, reference))
    return Export(scenario, a, tuple(float(v) for v in a.vector(scenario.__getitem__)),
                  tuple(checks), functions, _members(a), pose, reference)
