"""The hardened C API of export-c, probed from C: every bad parameter, time, pose and
observer state gets its exact return code (and, for a parameter, the field's C name),
an error leaves the observer state and the outputs bit-identical, and valid calls
succeed after errors. Built with gcc and clang under the exported strict flags with
AddressSanitizer and UndefinedBehaviorSanitizer; any sanitizer report fails."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

import wmrgen
from wmrgen.codegen._export import STRICT_FLAGS, export_c
from wmrgen.codegen._plan import export_plan

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer")
COMPILERS = ("gcc", "clang")
#: Words of a sanitizer report on stderr.
REPORTS = ("runtime error", "AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer")
#: The stable return codes of wmr.h.
CODES = {"WMR_OK": 0, "WMR_ERR_PARAM_NOT_FINITE": 1, "WMR_ERR_PARAM_RANGE": 2,
         "WMR_ERR_PARAM_CONSTRAINT": 3, "WMR_ERR_INPUT": 4, "WMR_ERR_OUTPUT": 5}
OK, NOT_FINITE, RANGE, CONSTRAINT, INPUT, OUTPUT = CODES.values()
NONE = "(none)"  # wmr_param_name of WMR_NO_FIELD

#: (id, scenario, assignments to the default wmr_params, code, reported field).
PARAM_CASES = [
    ("kL=nan", "circle_proposed", {"gains_kL": "NAN"}, NOT_FINITE, "gains_kL"),
    ("radius=+inf", "circle_proposed", {"path_radius": "INFINITY"}, NOT_FINITE, "path_radius"),
    ("kD=-inf", "circle_proposed", {"gains_kD": "-INFINITY"}, NOT_FINITE, "gains_kD"),
    ("center=nan", "circle_proposed", {"path_center_1": "NAN"}, NOT_FINITE, "path_center_1"),
    ("dt=nan", "circle_proposed", {"time_dt": "NAN"}, NOT_FINITE, "time_dt"),
    ("r=nan", "circle_proposed", {"robot_r": "NAN"}, NOT_FINITE, "robot_r"),
    ("dt=0", "circle_proposed", {"time_dt": "0.0"}, RANGE, "time_dt"),
    ("dt<0", "circle_proposed", {"time_dt": "-0.01"}, RANGE, "time_dt"),
    ("E=0", "circle_proposed", {"normaliser_E": "0.0"}, RANGE, "normaliser_E"),
    ("T=0", "circle_proposed", {"gains_T": "0.0"}, RANGE, "gains_T"),
    ("omega=0", "circle_proposed", {"path_omega": "0.0"}, RANGE, "path_omega"),
    ("radius=0", "circle_proposed", {"path_radius": "0.0"}, RANGE, "path_radius"),
    ("r<0", "circle_proposed", {"robot_r": "-0.5"}, RANGE, "robot_r"),
    ("L<0", "circle_proposed", {"observer_L": "-28.0"}, RANGE, "observer_L"),
    # det g = r: the compensation divides by it, a rule over the structure and r
    ("r=0", "circle_proposed", {"robot_r": "0.0"}, CONSTRAINT, "robot_r"),
    ("r=-0", "circle_proposed", {"robot_r": "-0.0"}, CONSTRAINT, "robot_r"),  # >= 0, yet 0
    ("slope=1.5", "circle_proposed", {"normaliser_slope": "1.5"}, CONSTRAINT, "normaliser_slope"),
    # E slope = 1 < 2 with each within its range: reported for slope, the rule's field
    ("E=0.25", "circle_proposed", {"normaliser_E": "0.25"}, CONSTRAINT, "normaliser_slope"),
    # the first failing check decides: finiteness before ranges, then struct order
    ("T=0,r=nan", "circle_proposed", {"gains_T": "0.0", "robot_r": "NAN"}, NOT_FINITE,
     "robot_r"),
    ("T=0,kD<0", "circle_proposed", {"gains_T": "0.0", "gains_kD": "-1.0"}, RANGE, "gains_kD"),
    ("E=0,slope=1", "circle_proposed", {"normaliser_E": "0.0", "normaliser_slope": "1.0"},
     RANGE, "normaliser_E"),
    ("kD=2", "circle_proposed", {"gains_kD": "2.0"}, OK, NONE),
    ("r=0,no-ndob", "circle_bflbc_r0", {"robot_r": "0.0"}, OK, NONE),  # no compensation
    ("r<0,no-ndob", "circle_bflbc_r0", {"robot_r": "-1.0"}, RANGE, "robot_r"),
    ("T=0,no-ndob", "circle_bflbc_r0", {"gains_T": "0.0"}, RANGE, "gains_T"),
    ("velocity=0", "straight_proposed", {"path_velocity_0": "0.0", "path_velocity_1": "0.0"},
     CONSTRAINT, "path_velocity_0"),
    ("velocity=inf", "straight_proposed", {"path_velocity_1": "INFINITY"}, NOT_FINITE,
     "path_velocity_1"),
    # the point law inverts g(theta) itself: r = 0 is refused with or without compensation
    ("point,r=0", "circle_point_zoh", {"robot_r": "0.0"}, CONSTRAINT, "robot_r"),
    ("point,kP=0", "circle_point_zoh", {"gains_kP": "0.0"}, RANGE, "gains_kP"),
    ("point,kP=2", "circle_point_zoh", {"gains_kP": "2.0"}, OK, NONE),
]

#: The scenarios whose exports are probed.
PROBED = sorted({case[1] for case in PARAM_CASES})

#: (id, t, pose, poison the observer state with NaN, code) of wmr_step with the defaults
#: of every probed scenario; the pose is the scenario's initial one when None.
STEP_CASES = [
    ("t=nan", "NAN", None, False, INPUT),
    ("t=+inf", "INFINITY", None, False, INPUT),
    ("t=-inf", "-INFINITY", None, False, INPUT),
    ("t<0", "-0.01", None, False, INPUT),
    ("t=-min", "-DBL_MIN", None, False, INPUT),  # the least negative normal time
    ("t=0", "0.0", None, False, OK),
    ("t=-0", "-0.0", None, False, OK),  # -0.0 is not below 0
    ("t=large", "1.0e6", None, False, OK),
    ("x=nan", "0.01", ("NAN", "0.6", "0.0"), False, INPUT),
    ("y=+inf", "0.01", ("0.0", "INFINITY", "0.0"), False, INPUT),
    ("theta=-inf", "0.01", ("0.0", "0.6", "-INFINITY"), False, INPUT),
    ("z=nan", "0.01", None, True, INPUT),
    # finite, valid inputs whose estimate overflows: d_hat = z + beta xi is infinite
    ("pose=1e308", "0.01", ("1.0e308", "-1.0e308", "0.0"), False, OUTPUT),
]

#: (id, pose0, code) of wmr_init with the defaults of every probed scenario.
INIT_CASES = [
    ("pose0=nan", ("NAN", "0.6", "0.0"), INPUT),
    ("pose0=+inf", ("0.0", "0.0", "INFINITY"), INPUT),
    ("pose0=-inf", ("-INFINITY", "0.6", "0.0"), INPUT),
    ("pose0=ok", ("1.0", "2.0", "0.5"), OK),
]

PROBE = r"""
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "wmr.h"

static const double POSE0[3] = {@pose0@};
#define T1 0.01

static void show(const char *name, const char *call, int code, const char *field, int same) {
    printf("%s|%s|%d|%s|%d\n", name, call, code, field, same);
}

/* The observer one sample into a run with the defaults. */
static void running(wmr_params *p, wmr_observer *obs) {
    wmr_output out;
    wmr_params_default(p);
    if (wmr_init(obs, p, POSE0) != WMR_OK || wmr_step(obs, p, 0.0, POSE0, &out) != WMR_OK) {
        show("setup", "running", -1, "-", 0);
    }
}

/* With the defaults, a step from obs equals the same step of a run that saw no error. */
static void recovers(const char *name, wmr_observer *obs) {
    wmr_params p;
    wmr_observer clean;
    wmr_output out, expected;
    int code;
    memset(&out, 0, sizeof out);
    memset(&expected, 0, sizeof expected);
    running(&p, &clean);
    code = wmr_step(obs, &p, T1, POSE0, &out);
    (void)wmr_step(&clean, &p, T1, POSE0, &expected);
    show(name, "recovery", code, "-", memcmp(obs, &clean, sizeof clean) == 0
                                      && memcmp(&out, &expected, sizeof out) == 0);
}

/* Every checked call with the parameters bad: codes, and nothing written on error. */
static void param_case(const char *name, const wmr_params *bad) {
    wmr_params p;
    wmr_observer obs, before;
    wmr_output out, untouched;
    double ref[5], ref_before[5];
    const double u[2] = {0.5, 0.1};
    int field = -2, code;
    running(&p, &obs);
    before = obs;
    memset(&out, 0x5a, sizeof out);
    untouched = out;
    memset(ref, 0x5a, sizeof ref);
    memcpy(ref_before, ref, sizeof ref);
    code = wmr_params_check(bad, &field);
    show(name, "wmr_params_check", code, wmr_param_name(field), 1);
    show(name, "wmr_params_check(NULL)", wmr_params_check(bad, NULL), "-", 1);
    code = wmr_step(&obs, bad, T1, POSE0, &out);
    show(name, "wmr_step", code, "-", memcmp(&obs, &before, sizeof obs) == 0
                                    && memcmp(&out, &untouched, sizeof out) == 0);
    if (code == WMR_OK) {
        obs = before;  /* a valid case stepped: back to the state recovery starts from */
    }
    code = wmr_init(&obs, bad, POSE0);
    show(name, "wmr_init", code, "-", memcmp(&obs, &before, sizeof obs) == 0);
    obs = before;
    code = wmr_observer_update_at(bad, &obs, POSE0, u);
    show(name, "wmr_observer_update_at", code, "-", memcmp(&obs, &before, sizeof obs) == 0);
    obs = before;
    code = wmr_reference_at(bad, T1, ref);
    show(name, "wmr_reference_at", code, "-", memcmp(ref, ref_before, sizeof ref) == 0);
    recovers(name, &obs);
}

/* wmr_step with the defaults at time t and pose (NaN in the observer state if poison). */
static void step_case(const char *name, double t, const double pose[3], int poison) {
    wmr_params p;
    wmr_observer obs, before;
    wmr_output out, untouched;
    int code;
    running(&p, &obs);
    if (poison) obs.z[0] = NAN;
    before = obs;
    memset(&out, 0x5a, sizeof out);
    untouched = out;
    code = wmr_step(&obs, &p, t, pose, &out);
    show(name, "wmr_step", code, "-", memcmp(&obs, &before, sizeof obs) == 0
                                    && memcmp(&out, &untouched, sizeof out) == 0);
    if (code == WMR_OK) obs = before;  /* a valid case stepped: back to where recovery starts */
    if (poison) {  /* a corrupted state needs wmr_init again; then the run goes on */
        code = wmr_init(&obs, &p, POSE0);
        if (code == WMR_OK) code = wmr_step(&obs, &p, 0.0, POSE0, &out);
        show(name, "reinit", code, "-", 1);
    }
    recovers(name, &obs);
}

/* wmr_init with the defaults from pose0. */
static void init_case(const char *name, const double pose0[3]) {
    wmr_params p;
    wmr_observer obs, before;
    int code;
    wmr_params_default(&p);
    memset(&obs, 0x5a, sizeof obs);
    before = obs;
    code = wmr_init(&obs, &p, pose0);
    show(name, "wmr_init", code, "-", code == WMR_OK || memcmp(&obs, &before, sizeof obs) == 0);
}

/* Non-finite inputs of the building blocks, and NULL pointers everywhere (each call
 * before the comparison of its effects: the order of arguments is unspecified). */
static void input_cases(void) {
    wmr_params p;
    wmr_observer obs, before;
    wmr_output out;
    double ref[5], ref_before[5];
    const double nan_u[2] = {NAN, 0.1}, inf_pose[3] = {0.0, INFINITY, 0.0}, u[2] = {0.5, 0.1};
    int field = -2, code;
    running(&p, &obs);
    before = obs;
    memset(&out, 0x5a, sizeof out);
    memset(ref, 0x5a, sizeof ref);
    memcpy(ref_before, ref, sizeof ref);
#define SAME_REF (memcmp(ref, ref_before, sizeof ref) == 0)
#define SAME_OBS (memcmp(&obs, &before, sizeof obs) == 0)
    code = wmr_reference_at(&p, NAN, ref);
    show("reference_t=nan", "wmr_reference_at", code, "-", SAME_REF);
    code = wmr_reference_at(&p, -1.0, ref);
    show("reference_t<0", "wmr_reference_at", code, "-", SAME_REF);
    code = wmr_reference_at(&p, T1, ref);
    show("reference_ok", "wmr_reference_at", code, "-", isfinite(ref[0]) && !SAME_REF);
    code = wmr_observer_update_at(&p, &obs, POSE0, nan_u);
    show("update_u=nan", "wmr_observer_update_at", code, "-", SAME_OBS);
    code = wmr_observer_update_at(&p, &obs, inf_pose, u);
    show("update_pose=inf", "wmr_observer_update_at", code, "-", SAME_OBS);
    code = wmr_observer_update_at(&p, &obs, POSE0, u);
    show("update_ok", "wmr_observer_update_at", code, "-", !SAME_OBS);
    obs = before;
    code = wmr_params_check(NULL, &field);
    show("null", "wmr_params_check", code, wmr_param_name(field), 1);
    code = wmr_init(NULL, &p, POSE0);
    show("null", "wmr_init(obs)", code, "-", 1);
    code = wmr_init(&obs, &p, NULL);
    show("null", "wmr_init(pose0)", code, "-", SAME_OBS);
    code = wmr_step(&obs, NULL, T1, POSE0, &out);
    show("null", "wmr_step(p)", code, "-", SAME_OBS);
    code = wmr_step(NULL, &p, T1, POSE0, &out);
    show("null", "wmr_step(obs)", code, "-", 1);
    code = wmr_step(&obs, &p, T1, NULL, &out);
    show("null", "wmr_step(pose)", code, "-", SAME_OBS);
    code = wmr_step(&obs, &p, T1, POSE0, NULL);
    show("null", "wmr_step(out)", code, "-", SAME_OBS);
    code = wmr_reference_at(&p, T1, NULL);
    show("null", "wmr_reference_at", code, "-", 1);
    code = wmr_observer_update_at(&p, NULL, POSE0, u);
    show("null", "wmr_observer_update_at", code, "-", 1);
#undef SAME_REF
#undef SAME_OBS
    recovers("null", &obs);
}

int main(void) {
    wmr_params p;
    int i;
    for (i = -1; i <= WMR_N_PARAMS; ++i) printf("name|%d|%s\n", i, wmr_param_name(i));
    for (i = WMR_OK; i <= WMR_ERR_OUTPUT + 1; ++i) printf("code|%d|%s\n", i, wmr_error_name(i));
    printf("no_field|%d\n", WMR_NO_FIELD);
@cases@    return 0;
}
"""


def _pose(values) -> str:
    return ", ".join(values)


def _calls(scenario: str) -> str:
    """main()'s calls of the probe's cases: the parameter cases of ``scenario``, and
    the input cases (run in every scenario's export)."""
    lines = []
    for name, where, assignments, _, _ in PARAM_CASES:
        if where == scenario:
            sets = " ".join(f"p.{field} = {value};" for field, value in assignments.items())
            lines.append(f'    wmr_params_default(&p); {sets} param_case("{name}", &p);')
    for i, (name, t, pose, poison, _) in enumerate(STEP_CASES):
        given = f"pose_{i}" if pose else "POSE0"
        declaration = (f"const double pose_{i}[3] = {{{_pose(pose)}}}; " if pose else "")
        lines.append(f'    {{ {declaration}step_case("{name}", {t}, {given}, {int(poison)}); }}')
    for i, (name, pose0, _) in enumerate(INIT_CASES):
        lines.append(f'    {{ const double pose0_{i}[3] = {{{_pose(pose0)}}}; '
                     f'init_case("{name}", pose0_{i}); }}')
    lines.append("    input_cases();")
    return "".join(line + "\n" for line in lines)


def _sanitizer_runtime(cc: str, folder: Path) -> None:
    """Skip unless ``cc`` can build and run a sanitized program here."""
    source = folder / "empty.c"
    source.write_text("int main(void) { return 0; }\n")
    built = subprocess.run([cc, *SANITIZE, "-o", str(folder / "empty"), str(source)],
                           capture_output=True, text=True, check=False)
    if built.returncode != 0:
        pytest.skip(f"{Path(cc).name} has no sanitizer runtime here: {built.stderr.strip()[:200]}")
    ran = subprocess.run([str(folder / "empty")], capture_output=True, text=True, check=False)
    if ran.returncode != 0:
        pytest.skip(f"sanitized programs of {Path(cc).name} do not run here: "
                    f"{ran.stderr.strip()[:200]}")


class Probe:
    """The probe's output for one scenario and compiler: calls by case, names, codes."""

    def __init__(self, stdout: str, stderr: str, returncode: int):
        self.stderr, self.returncode = stderr, returncode
        self.calls: dict[str, list[tuple[str, int, str, bool]]] = {}
        self.names: dict[int, str] = {}
        self.codes: dict[str, int] = {}
        self.no_field = None
        for line in stdout.splitlines():
            kind, *rest = line.split("|")
            if kind == "name":
                self.names[int(rest[0])] = rest[1]
            elif kind == "code":
                self.codes[rest[1]] = int(rest[0])
            elif kind == "no_field":
                self.no_field = int(rest[0])
            else:
                call, code, field, same = rest
                self.calls.setdefault(kind, []).append((call, int(code), field, bool(int(same))))


#: The slow tier: every probe is built under the address and undefined-behaviour
#: sanitizers by gcc and clang.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    """probe(scenario, compiler): the probe built in an export of ``scenario`` and run
    (built once per pair; skipped when the compiler or its sanitizer runtime is missing)."""
    built: dict[tuple[str, str], Probe] = {}

    def probe(scenario: str, compiler: str) -> Probe:
        if (scenario, compiler) in built:
            return built[scenario, compiler]
        cc = shutil.which(compiler)
        if cc is None:
            pytest.skip(f"{compiler} is not installed (.ci/run installs it)")
        folder = tmp_path_factory.mktemp(f"{scenario}-{compiler}")
        _sanitizer_runtime(cc, folder)
        loaded = wmrgen.load_scenario(SCENARIOS / f"{scenario}.toml")
        export = folder / "export"
        export_c(loaded.with_values({"time.control": "zoh", "time.t_end": 5.0}), export)
        pose0 = ", ".join(repr(float(v)) for v in loaded.initial_pose)
        (export / "probe.c").write_text(PROBE.replace("@pose0@", pose0)
                                        .replace("@cases@", _calls(scenario)))
        compiled = subprocess.run(
            [cc, "-O1", "-g", *STRICT_FLAGS, *SANITIZE, "-o", "probe", "probe.c", "wmr.c",
             "wmr_generated_unit.c", "-lm"], cwd=export, capture_output=True, text=True,
            check=False)
        assert compiled.returncode == 0, compiled.stdout + compiled.stderr  # -Werror: no warning
        ran = subprocess.run([str(export / "probe")], cwd=export, capture_output=True, text=True,
                             timeout=120, check=False)
        built[scenario, compiler] = Probe(ran.stdout, ran.stderr, ran.returncode)
        return built[scenario, compiler]

    return probe


def _param_expected(code: int, field: str) -> list[tuple[str, int, str, bool]]:
    """What param_case shows for parameters with ``code``: every call refuses them (or
    accepts them) unchanged-handed, and a default step after it matches a clean run."""
    return [("wmr_params_check", code, field, True), ("wmr_params_check(NULL)", code, "-", True),
            ("wmr_step", code, "-", code != OK), ("wmr_init", code, "-", code != OK),
            ("wmr_observer_update_at", code, "-", code != OK),
            ("wmr_reference_at", code, "-", code != OK), ("recovery", OK, "-", True)]


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("scenario", PROBED)
def test_probe_runs_clean_under_the_sanitizers(probes, scenario, compiler):
    probe = probes(scenario, compiler)
    assert probe.returncode == 0, probe.stderr[-3000:]
    assert not any(word in probe.stderr for word in REPORTS), probe.stderr[-3000:]
    assert "setup" not in probe.calls  # every case started from a valid running state


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("name, scenario, assignments, code, field", PARAM_CASES,
                         ids=[case[0] for case in PARAM_CASES])
def test_parameters_get_their_code_and_field(probes, compiler, name, scenario, assignments,
                                             code, field):
    """Each call returns the check's code; wmr_params_check names the field; on error
    the observer state, out and ref are bit-identical; a valid step still succeeds."""
    assert probes(scenario, compiler).calls[name] == _param_expected(code, field)


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("scenario", PROBED)
@pytest.mark.parametrize("name, t, pose, poison, code", STEP_CASES,
                         ids=[case[0] for case in STEP_CASES])
def test_step_inputs_get_their_code(probes, compiler, scenario, name, t, pose, poison, code):
    """Non-finite or negative t, non-finite pose or observer state: WMR_ERR_INPUT; an
    overflowing estimate: WMR_ERR_OUTPUT; out and obs untouched either way."""
    calls = probes(scenario, compiler).calls[name]
    expected = [("wmr_step", code, "-", code != OK)]  # untouched exactly when refused
    if poison:
        expected.append(("reinit", OK, "-", True))
    assert calls == [*expected, ("recovery", OK, "-", True)]


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("scenario", PROBED)
@pytest.mark.parametrize("name, pose0, code", INIT_CASES, ids=[case[0] for case in INIT_CASES])
def test_init_refuses_a_non_finite_pose(probes, compiler, scenario, name, pose0, code):
    assert probes(scenario, compiler).calls[name] == [("wmr_init", code, "-", True)]


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("scenario", PROBED)
def test_building_blocks_and_null_pointers(probes, compiler, scenario):
    calls = probes(scenario, compiler).calls
    assert calls["reference_t=nan"] == [("wmr_reference_at", INPUT, "-", True)]
    assert calls["reference_t<0"] == [("wmr_reference_at", INPUT, "-", True)]
    assert calls["reference_ok"] == [("wmr_reference_at", OK, "-", True)]
    assert calls["update_u=nan"] == [("wmr_observer_update_at", INPUT, "-", True)]
    assert calls["update_pose=inf"] == [("wmr_observer_update_at", INPUT, "-", True)]
    assert calls["update_ok"] == [("wmr_observer_update_at", OK, "-", True)]
    null = {call: (code, field, same) for call, code, field, same in calls["null"]}
    assert null.pop("wmr_params_check") == (INPUT, NONE, True)
    assert null.pop("recovery") == (OK, "-", True)
    assert null == {call: (INPUT, "-", True) for call in null} and len(null) == 8


@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.parametrize("scenario", PROBED)
def test_names_of_fields_and_codes(probes, scenario, compiler):
    probe = probes(scenario, compiler)
    plan = export_plan(wmrgen.load_scenario(SCENARIOS / f"{scenario}.toml"))
    fields = [e.c_name for e in plan.entries]
    assert probe.names == {-1: NONE, **dict(enumerate(fields)), len(fields): NONE}
    assert probe.codes == {**CODES, "(unknown code)": CODES["WMR_ERR_OUTPUT"] + 1}
    assert probe.no_field == -1
