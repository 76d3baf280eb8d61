"""Text of the standalone C folder that ``wmrgen export-c`` writes: the API
header and source over the generated functions, the example, the build files
and the README. Pure string templates; :mod:`wmrgen.export` fills them."""

from __future__ import annotations

import casadi as ca

from .parameters import PARAMETER_NAMES, SIGNAL_NAMES, Scenario

GENERATED = "wmr_generated"
UNITS = {
    "r": "m, configuration centre to wheel centre, eq (1)",
    "k1": "1/s, eq (5)", "k2": "1/m^2, eq (5)", "k3": "1/m, eq (5)",
    "kD": "1/s, eq (6)", "kL": "1/m^2, eq (6)", "ktheta": "1/s, eq (6)", "T": "s, ramp time constant, eq (6)",
    "E": "m, normaliser bound", "slope": "1/m, normaliser membership slope (E*slope >= 2)",
    "L": "1/s, observer gain, eq (10), (20)", "cx": "-, compensation gain, eq (13)",
    "cy": "-, compensation gain, eq (13)", "disturbance_scale": "-, slip model of the example plant, eq (2)-(4)",
    "path_x0": "m", "path_y0": "m", "path_vx": "m/s", "path_vy": "m/s", "path_radius": "m",
    "path_omega": "rad/s", "path_phase": "rad", "dt": "s, sample time",
}
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion")
#: Return code of wmr_step for a parameter set the composite law cannot use (r = 0).
INVALID_PARAMETERS = 2
#: Parameters that are structural in an export: fixed by the scenario, not in the struct.
FLAGS = ("use_bflbc", "compensate")
UNUSED_PATH = {"line": ("path_radius", "path_omega", "path_phase"),
               "circle": ("path_vx", "path_vy")}


def struct_fields(scenario: Scenario) -> list[str]:
    """Parameter names that stay runtime fields of the exported struct."""
    fixed = set(FLAGS) | set(UNUSED_PATH[scenario.path.kind])
    return [name for name in PARAMETER_NAMES if name not in fixed]


def _c_number(value: float) -> str:
    text = repr(float(value))
    return text if ("." in text or "e" in text) else text + ".0"


def api_header(scenario: Scenario) -> str:
    fields = struct_fields(scenario)
    members = "\n".join(f"    double {name};  /* [{UNITS[name]}] */" for name in fields)
    return f"""/* wmr.h: standalone BFLBC + NDOB controller for scenario "{scenario.name}".
 * Law: {scenario.controller.law}{' + NDOB compensation' if scenario.controller.ndob else ''};
 * path family: {scenario.path.kind}. C99, no allocation, no global state. */
#ifndef WMR_H
#define WMR_H

/* Runtime parameters; wmr_params_default() gives the scenario's values. */
typedef struct {{
{members}
}} wmr_params;

/* Observer internal state z [m/s] of the discrete NDOB: d_hat = z + beta xi. */
typedef struct {{
    double z[2];
}} wmr_observer;

/* One controller sample. */
typedef struct {{
    double v;          /* forward velocity command [m/s], eq (11) */
    double w;          /* angular velocity command [rad/s], eq (11) */
    double d_hat[2];   /* disturbance estimate (world x, y) [m/s], eq (8) */
    double e[3];       /* posture error e_D [m], e_L [m], e_theta [rad] */
    double e_D_norm;   /* normalised error n(e_D) [m] */
    double ref[5];     /* x_d [m], y_d [m], theta_d [rad], v_r [m/s], w_r [rad/s] */
}} wmr_output;

void wmr_params_default(wmr_params *p);
/* Start the observer at pose0 = (x [m], y [m], theta [rad]) so that d_hat(0) = 0. */
void wmr_init(wmr_observer *obs, const wmr_params *p, const double pose0[3]);
/* One sample at time t [s] with measured pose: fills out, advances obs.
 * Hold (out->v, out->w) until the next sample, p->dt later. Returns 0 on success,
 * 2 when the parameters cannot be used (the composite law with p->r == 0). */
int wmr_step(wmr_observer *obs, const wmr_params *p, double t, const double pose[3],
             wmr_output *out);

/* Building blocks (same parameters): normaliser n(e) [m], reference at t, and
 * the observer update alone for an input (v, w) held since the last sample. */
double wmr_normalise(const wmr_params *p, double e);
void wmr_reference_at(const wmr_params *p, double t, double ref[5]);
void wmr_observer_update_at(const wmr_params *p, wmr_observer *obs, const double pose[3],
                            const double u[2]);

/* The example plant: pose after one RK4 step of dt with u = (v, w) held, and
 * the slip disturbance (world x, y) [m/s] of eq (2)-(4). */
void wmr_plant_step_example(const wmr_params *p, const double pose[3], const double u[2],
                            double pose_next[3]);
void wmr_disturbance_example(const wmr_params *p, const double pose[3], const double u[2],
                             double d[2]);

#endif
"""


def _runner(f: ca.Function) -> str:
    """A static C function calling generated ``f`` with stack work arrays; its last
    input, the parameter vector q, is packed from the struct."""
    name = f.name()
    return f"""static int run_{name}(const wmr_params *p, const double *const *in, double *const *out) {{
    double q[WMR_N_PARAMS];
    const casadi_real *arg[{f.sz_arg()}];
    casadi_real *res[{f.sz_res()}];
    casadi_int iw[{max(f.sz_iw(), 1)}];
    casadi_real w[{max(f.sz_w(), 1)}];
    int i;
    pack(p, q);
    for (i = 0; i < {f.n_in() - 1}; ++i) arg[i] = in[i];
    arg[{f.n_in() - 1}] = q;
    for (i = 0; i < {f.n_out()}; ++i) res[i] = out[i];
    return {name}(arg, res, iw, w, 0);
}}
"""


def api_source(scenario: Scenario, functions) -> str:
    fields = struct_fields(scenario)
    defaults = dict(zip(PARAMETER_NAMES, scenario.parameter_vector()))
    assign = "\n".join(f"    p->{n} = {_c_number(defaults[n])};" for n in fields)
    pack = ", ".join(f"p->{n}" for n in fields)
    runners = "\n".join(_runner(f) for f in functions)
    r_check = (f"    if (p->r == 0.0) return {INVALID_PARAMETERS};  /* g^-1 of eq (13) needs r != 0 */\n"
               if scenario.controller.ndob else "")
    return f"""/* wmr.c: the API of wmr.h over the CasADi-generated functions of {GENERATED}.c.
 * Work arrays live on the stack, sized when the folder was exported. */
#include "wmr.h"
#include "{GENERATED}.h"

#define WMR_N_PARAMS {len(fields)}

static void pack(const wmr_params *p, double q[WMR_N_PARAMS]) {{
    const double values[WMR_N_PARAMS] = {{{pack}}};
    int i;
    for (i = 0; i < WMR_N_PARAMS; ++i) q[i] = values[i];
}}

{runners}
void wmr_params_default(wmr_params *p) {{
{assign}
}}

void wmr_init(wmr_observer *obs, const wmr_params *p, const double pose0[3]) {{
    const double *in[1];
    double *out[1];
    in[0] = pose0;
    out[0] = obs->z;
    (void)run_wmr_observer_init(p, in, out);
}}

int wmr_step(wmr_observer *obs, const wmr_params *p, double t, const double pose[3],
             wmr_output *out) {{
    double u[2], z_next[2];
    const double *in[3];
    double *res[6];
    int status;
    in[0] = &t;
    in[1] = pose;
    in[2] = obs->z;
    res[0] = u;
    res[1] = z_next;
    res[2] = out->d_hat;
    res[3] = out->e;
    res[4] = &out->e_D_norm;
    res[5] = out->ref;
{r_check}    status = run_wmr_controller(p, in, res);
    if (status != 0) return status;
    out->v = u[0];
    out->w = u[1];
    obs->z[0] = z_next[0];
    obs->z[1] = z_next[1];
    return 0;
}}

double wmr_normalise(const wmr_params *p, double e) {{
    double n = 0.0;
    const double *in[1];
    double *out[1];
    in[0] = &e;
    out[0] = &n;
    (void)run_wmr_normaliser(p, in, out);
    return n;
}}

void wmr_reference_at(const wmr_params *p, double t, double ref[5]) {{
    const double *in[1];
    double *out[1];
    in[0] = &t;
    out[0] = ref;
    (void)run_wmr_reference(p, in, out);
}}

void wmr_observer_update_at(const wmr_params *p, wmr_observer *obs, const double pose[3],
                            const double u[2]) {{
    double z_next[2];
    const double *in[3];
    double *out[1];
    in[0] = obs->z;
    in[1] = pose;
    in[2] = u;
    out[0] = z_next;
    (void)run_wmr_observer_update(p, in, out);
    obs->z[0] = z_next[0];
    obs->z[1] = z_next[1];
}}

void wmr_plant_step_example(const wmr_params *p, const double pose[3], const double u[2],
                            double pose_next[3]) {{
    const double *in[2];
    double *out[1];
    in[0] = pose;
    in[1] = u;
    out[0] = pose_next;
    (void)run_wmr_plant_step(p, in, out);
}}

void wmr_disturbance_example(const wmr_params *p, const double pose[3], const double u[2],
                             double d[2]) {{
    const double *in[2];
    double *out[1];
    in[0] = pose;
    in[1] = u;
    out[0] = d;
    (void)run_wmr_disturbance(p, in, out);
}}
"""


def example_main(scenario: Scenario) -> str:
    pose = ", ".join(_c_number(v) for v in scenario.robot.initial_pose)
    header = ",".join(SIGNAL_NAMES)
    return f"""/* main.c: closes the loop of wmr_step against the example plant (RK4 at dt,
 * input held over each sample) and writes the CSV of `wmrgen sim` (zoh mode). */
#include <stdio.h>
#include "wmr.h"

#define N_STEPS {scenario.time.n_steps}L

int main(int argc, char **argv) {{
    const char *path = argc > 1 ? argv[1] : "trajectory.csv";
    const double pose0[3] = {{{pose}}};
    double pose[3], next[3], u[2], d[2];
    wmr_params p;
    wmr_observer obs;
    wmr_output out;
    FILE *file;
    long k;
    int i;

    wmr_params_default(&p);
    for (i = 0; i < 3; ++i) pose[i] = pose0[i];
    wmr_init(&obs, &p, pose);
    file = fopen(path, "w");
    if (!file) {{
        perror(path);
        return 1;
    }}
    fprintf(file, "{header}\\n");
    for (k = 0; k <= N_STEPS; ++k) {{
        const double t = (double)k * p.dt;
        if (wmr_step(&obs, &p, t, pose, &out) != 0) {{
            fprintf(stderr, "wmr_step failed at t = %g\\n", t);
            fclose(file);
            return 1;
        }}
        u[0] = out.v;
        u[1] = out.w;
        wmr_disturbance_example(&p, pose, u, d);
        fprintf(file, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,", t, pose[0], pose[1], pose[2], u[0], u[1]);
        fprintf(file, "%.17g,%.17g,%.17g,%.17g,%.17g,", out.ref[0], out.ref[1], out.ref[2], out.ref[3], out.ref[4]);
        fprintf(file, "%.17g,%.17g,%.17g,%.17g,", out.e[0], out.e[1], out.e[2], out.e_D_norm);
        fprintf(file, "%.17g,%.17g,%.17g,%.17g\\n", d[0], d[1], out.d_hat[0], out.d_hat[1]);
        wmr_plant_step_example(&p, pose, u, next);
        for (i = 0; i < 3; ++i) pose[i] = next[i];
    }}
    if (fclose(file) != 0) {{
        perror(path);
        return 1;
    }}
    return 0;
}}
"""


MAKEFILE = f"""# Standalone controller: `make` builds the example, `make run` writes trajectory.csv.
# Honours CC, CFLAGS, CPPFLAGS, LDFLAGS and LDLIBS as usual.
CC ?= cc
CFLAGS ?= -O2 {' '.join(STRICT_FLAGS)}
LDLIBS += -lm
OBJECTS = wmr.o {GENERATED}_unit.o main.o

all: example

example: $(OBJECTS)
\t$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $(OBJECTS) $(LDLIBS)

%.o: %.c wmr.h {GENERATED}.h
\t$(CC) $(CPPFLAGS) $(CFLAGS) -c -o $@ $<

run: example
\t./example trajectory.csv

clean:
\trm -f example *.o *.su trajectory.csv

.PHONY: all run clean
"""

CMAKELISTS = f"""cmake_minimum_required(VERSION 3.13)
project(wmr_controller C)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
add_library(wmr STATIC wmr.c {GENERATED}_unit.c)
target_include_directories(wmr PUBLIC ${{CMAKE_CURRENT_SOURCE_DIR}})
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(wmr PUBLIC ${{MATH_LIBRARY}})
endif()
add_executable(example main.c)
target_link_libraries(example PRIVATE wmr)
"""

UNIT = f"""/* The CasADi-generated C, compiled as one unit. CasADi gives every generated
 * function the same signature (arg, res, iw, w, mem) and leaves the arguments
 * a function does not use unreferenced; that is the one warning of
 * -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion its output cannot meet,
 * and the only one switched off, here and for this file only. */
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include "{GENERATED}.c"
"""


def readme(scenario: Scenario, measured: dict) -> str:
    fields = struct_fields(scenario)
    table = "\n".join(f"| `{n}` | {UNITS[n]} |" for n in fields)
    if measured:
        stack_rows = "\n".join(f"| `{name}` | {amount} | {kind} |"
                               for name, (amount, kind) in sorted(measured["stack"].items()))
        size_rows = "\n".join(f"| `{obj}` | {s['text']} | {s['data']} | {s['bss']} |"
                              for obj, s in measured["sizes"].items())
        numbers = f"""Measured when this folder was exported ({measured['compiler']} {measured['flags']}):

A call of `wmr_step` needs at most **{measured['wmr_step_chain_bytes']} bytes** of stack: the sum
of the frames on its call chain (wmr_step, run_wmr_controller, wmr_controller and
the largest generated body), from `-fstack-usage`. Per function (bytes):

| function | bytes | kind |
|---|---|---|
{stack_rows}

Code size (`size`, bytes):

| object | text | data | bss |
|---|---|---|---|
{size_rows}
"""
    else:
        numbers = "Stack use and code size were not measured: no C compiler or `size` was found at export.\n"
    return f"""# Standalone C controller: {scenario.name}

{scenario.description}

Generated by `wmrgen export-c` from the same CasADi graphs the simulator
runs in its `zoh` mode: a digital controller with sample time dt that, at each
sample, reads the pose, computes (v, w) from the current disturbance estimate
and holds it until the next sample, and advances the discrete observer.
Law: **{scenario.controller.law}**{' with NDOB compensation' if scenario.controller.ndob else ''};
path family: **{scenario.path.kind}**. The numbers of the scenario are the
defaults of `wmr_params`. C99, no dynamic allocation (work arrays are on the
stack with sizes fixed at export), no global mutable state, no CasADi runtime:
only a C compiler and libm.

## Build and run

```sh
make run                     # builds ./example, writes trajectory.csv
make CC=clang CFLAGS='-O2 -g' run
cmake -S . -B build && cmake --build build
```

`trajectory.csv` has the columns of `wmrgen sim`'s `out/<name>/trajectory.csv`.

## API (`wmr.h`)

```c
wmr_params p;  wmr_observer obs;  wmr_output out;
wmr_params_default(&p);                 /* the scenario's numbers */
wmr_init(&obs, &p, pose0);              /* z(0) so that d_hat(0) = 0 (reading R2) */
for (;;) {{                              /* every p.dt seconds */
    wmr_step(&obs, &p, t, pose, &out);  /* pose = (x [m], y [m], theta [rad]) */
    drive(out.v, out.w);                /* [m/s], [rad/s], held until the next sample */
}}
```

| function | what it implements |
|---|---|
| `wmr_step` | reference by AD of the path (theta_d, v_r, w_r); Kanayama errors; fuzzy normaliser n(e_D); eq (6) (BFLBC) or eq (5) (BC); compensation u = eta - g^-1 C d_hat, eq (11)-(13); discrete NDOB update |
| `wmr_init` | z0 = -beta xi0, beta = (1 - exp(-L dt)) / dt |
| `wmr_normalise` | fuzzy normaliser: Takagi-Sugeno, logistic memberships, n'(0) = 1 |
| `wmr_reference_at` | x_d, y_d, theta_d, v_r, w_r at t |
| `wmr_plant_step_example`, `wmr_disturbance_example` | the example's plant: eq (1)-(4), RK4 with held input |

The discrete observer is the exact discretisation of d_hat' = L (d - d_hat)
with the step's mean disturbance, d_hat_k = z_k + beta xi_k,
z_(k+1) = exp(-L dt) d_hat_k - beta (xi_k + G_k u_k), G_k the exact integral of
g(theta) over the step: stable for any L dt and unbiased for a constant slip.

### Parameters (`wmr_params`)

| field | unit, meaning |
|---|---|
{table}

## Size

{numbers}
## Warnings

Everything compiles with `{' '.join(STRICT_FLAGS)}` under gcc and clang.
CasADi's generated functions share one signature and leave unused arguments
unreferenced, so `-Wunused-parameter` is switched off for
`{GENERATED}_unit.c` (the file that includes the generated C) and nowhere else.
"""


