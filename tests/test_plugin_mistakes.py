"""Plug-in authors' mistakes (wmrgen.model._plugin, the registry): each is one line on
stderr, exit status 1, naming the plug-in, the function and the fix, without a
traceback; a broken plug-in is said once and only where it matters; a grid axis no
cell reads is refused.

Each plug-in is a module and a dist-info in a folder of its own put on sys.path
(tests/plugin_site.py), and each command runs in this process (``wmrgen.cli.main``),
its stderr and warnings captured as the process would print them.
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import textwrap
import traceback
import warnings
from types import SimpleNamespace

import casadi as ca
import pytest
from plugin_site import plugin_site

import wmrgen
from wmrgen.cli import main
from wmrgen.errors import ComponentError, ScenarioError
from wmrgen.model import LAWS, PATHS, PLANTS
from wmrgen.model._structure import _assemble
from wmrgen.scenario import Scenario

#: The gains of eq (5), shared with the built-in conventional law, and the imports.
HEADER = """\
import math
import casadi as ca
from wmrgen.components import (ConventionalBackstepping, Law, Parameter, Path, Plant,
                               POSITIVE, Candidate, State, lyapunov)
K1, K2, K3 = ConventionalBackstepping.parameters
"""
#: A scenario short enough for any command, on the paper's circle.
SCENARIO = 'name = "{name}"\n[time]\nt_end = 0.5\n[controller]\nlaw = "{law}"\nndob = false\n'


def _law(body: str, name: str = "mistaken", extra: str = "") -> str:
    """A law class ``Mistaken`` whose control() runs ``body`` (statements; ``u`` is
    eq (5)'s command), its class body holding ``extra`` too."""
    def indented(text, by):
        return textwrap.indent(textwrap.dedent(text).strip("\n"), " " * by)
    return HEADER + f"""
class Mistaken(Law):
    name = "{name}"
    description = "a law with a mistake"
    parameters = (K1, K2, K3)
{indented(extra, 4)}

    def control(self, c):
        u = ConventionalBackstepping().control(c)
{indented(body, 8)}
        return u
"""


@pytest.fixture
def install(tmp_path, monkeypatch):
    """``install(module, source, entry_points, folder="a")``: a plug-in package put on
    sys.path ahead of the others installed before it in the test; the registries
    load it on next use. Removed, with its modules, when the test ends."""
    registries = (LAWS, PATHS, PLANTS)
    for registry in registries:
        monkeypatch.setattr(registry, "_all", None)
        monkeypatch.setattr(registry, "_skipped", {}, raising=False)
        monkeypatch.setattr(registry, "_warned", set(), raising=False)
    modules = []

    def put(module: str, source: str, entry_points: str, folder: str = "a"):
        plugin_site(tmp_path / folder, module, source, entry_points)
        monkeypatch.syspath_prepend(str(tmp_path / folder / "site"))
        modules.append(module)
        for registry in registries:
            registry._all = None

    _assemble.cache_clear()
    yield put
    _assemble.cache_clear()
    for module in modules:
        sys.modules.pop(module, None)


def _command(argv: list[str], cwd) -> SimpleNamespace:
    """``wmrgen ARGV`` in this process, in ``cwd``: its exit status, stdout and stderr
    as the process would print them (warnings included; an escaping exception is
    written as the interpreter would, a traceback)."""
    stdout, stderr = io.StringIO(), io.StringIO()

    def show(message, category, filename, lineno, file=None, line=None):
        stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    with contextlib.chdir(cwd), contextlib.redirect_stdout(stdout), \
            contextlib.redirect_stderr(stderr), warnings.catch_warnings():
        warnings.resetwarnings()
        warnings.simplefilter("default")
        warnings.showwarning = show
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        except BaseException:  # noqa: BLE001 -- a crash is what the checks look for
            traceback.print_exc(file=stderr)
            code = 1
    return SimpleNamespace(code=code, stdout=stdout.getvalue(), stderr=stderr.getvalue())


def _sim(tmp_path, law: str, name: str = "run") -> SimpleNamespace:
    (tmp_path / f"{name}.toml").write_text(SCENARIO.format(name=name, law=law))
    return _command(["sim", f"{name}.toml", "--out", "out"], tmp_path)


def _one_line(run, *words: str) -> str:
    """The one error line of a failed command, holding every one of ``words``."""
    lines = run.stderr.splitlines()
    assert run.code == 1 and "Traceback" not in run.stderr and len(lines) == 1, run.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


# -- Python on CasADi symbols ---------------------------------------------------------------
TRUTH = ("a Python if, while", "ca.if_else", "ca.fmax")
NUMBER = ("a Python number asked of a CasADi symbol", "ca.sin")
INTEGER = ("an integer asked of a CasADi symbol", "ca.if_else")


@pytest.mark.parametrize("body, words", [
    ("if c.e[0] > 0:\n    u = 2 * u", TRUTH),
    ("while c.e[0] > 0:\n    break", TRUTH),
    ("u[0] = max(u[0], 0)", TRUTH),
    ("if 0 < c.e[0] < 1:\n    u = 2 * u", TRUTH),
    ("u[0] = u[0] + float(c.e[0])", NUMBER),
    ("u[0] = u[0] + math.sin(c.e[0])", NUMBER),
    ("if math.isfinite(c.e[0]):\n    u = 2 * u", NUMBER),
    ("u[0] = u[0] + [1.0, 2.0][c.e[0]]", INTEGER),
    ("u[0] = u[0] + int(c.e[0])", INTEGER),
], ids=["if", "while", "max", "chained", "float", "math.sin", "math.isfinite", "index", "int"])
def test_python_on_a_symbol_in_control_is_one_line_naming_the_fix(install, tmp_path, body,
                                                                  words):
    install("symbol_law", _law(body), "[wmrgen.laws]\nmistaken = symbol_law:Mistaken\n")
    run = _sim(tmp_path, "mistaken")
    line = _one_line(run, "plug-in law 'mistaken'", "symbol_law:Mistaken", "Mistaken.control()",
                     "symbol_law.py:", *words)
    assert line.startswith("wmrgen: error: ")


PATH_SOURCE = HEADER + """
SIZE = Parameter("path.size", 3.0, "m", "half width", rule=POSITIVE)

class Eight(Path):
    name = "eight"
    description = "a figure eight"
    parameters = (SIZE,)

    def position(self, t, p):
{body}
        return 10.0 + p[SIZE] * ca.vertcat(ca.sin(t), ca.sin(t) * ca.cos(t))
"""


@pytest.mark.parametrize("body, words", [
    ("        if t > 5:\n            t = t - 5", TRUTH),
    ("        t = t + math.exp(t)", NUMBER),
    ("        t = t * p['path.scale']", ("reads parameter 'path.scale'", "Eight.parameters")),
], ids=["if", "math.exp", "undeclared"])
def test_a_mistake_in_position_is_one_line(install, tmp_path, body, words):
    install("eight_path", PATH_SOURCE.format(body=body), "[wmrgen.paths]\neight = eight_path:Eight\n")
    (tmp_path / "e.toml").write_text('name = "e"\n[time]\nt_end = 0.5\n[path]\nkind = "eight"\n')
    run = _command(["sim", "e.toml", "--out", "out"], tmp_path)
    _one_line(run, "plug-in path 'eight'", "Eight.position()", "eight_path.py:", *words)


def test_float_of_a_symbol_is_refused_only_inside_plug_in_code(install, tmp_path):
    """CasADi's own answer (nan) is kept everywhere else."""
    install("float_law", _law("u[0] = u[0] + float(c.e[0])"),
            "[wmrgen.laws]\nmistaken = float_law:Mistaken\n")
    with pytest.raises(ComponentError, match=r"Mistaken\.control\(\) at .*float_law\.py:\d+: "
                                             "a Python number asked of a CasADi symbol"):
        wmrgen.simulate(Scenario(values={"controller.law": "mistaken", "time.t_end": 0.5}))
    assert math.isnan(float(ca.SX.sym("x")))


# -- parameters a component does not declare -------------------------------------------------
UNDECLARED = ("reads parameter 'gains.kD', which no component of this graph declares",
              "Mistaken.parameters", "share that component's Parameter object")


@pytest.mark.parametrize("body, extra, where", [
    ("u[0] = u[0] + c.p['gains.kD'] * c.e[0]", "", "Mistaken.control()"),
    ("u[0] = u[0] + c.state[0]", """
        states = (State("integral_e_D", "m s", "integral of e_D"),)
        def state_rate(self, c):
            return c.p["gains.kD"] * c.e[0]
        """, "Mistaken.state_rate()"),
    ("", """
        candidates = (Candidate("V", lambda c: lyapunov(c.e, c.p["gains.kD"])),)
        """, "the lyapunov of candidate 'V', Mistaken.<lambda>()"),
], ids=["control", "state_rate", "candidate"])
def test_reading_an_undeclared_parameter_is_one_line(install, tmp_path, body, extra, where):
    install("undeclared_law", _law(body, extra=extra),
            "[wmrgen.laws]\nmistaken = undeclared_law:Mistaken\n")
    command = "verify" if "candidate" in where else "sim"
    (tmp_path / "u.toml").write_text(SCENARIO.format(name="u", law="mistaken"))
    run = _command([command, "u.toml", "--out", "out"], tmp_path)
    _one_line(run, "plug-in law 'mistaken'", where, "undeclared_law.py:", *UNDECLARED)


def test_a_built_in_s_key_read_through_its_code_names_the_plug_in(install, tmp_path):
    """A subclass of BFLBC that declares only some of its keys: the read is in
    wmrgen's code, the mistake the plug-in's declaration."""
    source = HEADER + textwrap.dedent("""
        from wmrgen.components import BoundedFuzzyBackstepping

        class Partial(BoundedFuzzyBackstepping):
            name = "partial"
            parameters = BoundedFuzzyBackstepping.parameters[1:]
        """)
    install("partial_law", source, "[wmrgen.laws]\npartial = partial_law:Partial\n")
    run = _sim(tmp_path, "partial")
    _one_line(run, "plug-in law 'partial'", "Partial.control()", "reads parameter 'gains.",
              "Partial.parameters")


#: Eq (5)'s claim (it holds, so verify certifies it) with its e_D^2 said as a sector
#: e_D f(e_D) whose f is written with a Python if.
SECTOR = """
    def claim(c):
        first, *rest = ConventionalBackstepping.candidates[0].claim(c)
        sector = Sector("e_D", lambda x: x if x > 0 else x)
        return [Term("e_D f(e_D)", first.coefficient, first.factor, sector), *rest]
    candidates = (Candidate("V", ConventionalBackstepping.candidates[0].lyapunov, claim),)
    """


def test_python_on_a_symbol_in_a_claim_s_sector_is_one_line(install, tmp_path):
    """verify calls a sector function long after the claim returned it."""
    install("sector_law", _law("", extra=SECTOR).replace("lyapunov)", "lyapunov, Sector, Term)"),
            "[wmrgen.laws]\nmistaken = sector_law:Mistaken\n")
    (tmp_path / "s.toml").write_text(SCENARIO.format(name="s", law="mistaken"))
    run = _command(["verify", "s.toml", "--out", "out"], tmp_path)
    _one_line(run, "plug-in law 'mistaken'", "the sector function of term 'e_D f(e_D)' in the "
              "claim of candidate 'V'", "sector_law.py:", *TRUTH)


# -- plug-ins that cannot be taken ------------------------------------------------------------
@pytest.mark.parametrize("source, words", [
    ("import scipy_special_thing\n", ("ModuleNotFoundError", "install 'scipy_special_thing'")),
    ("raise ImportError('needs libfoo 2')\n", ("ImportError: needs libfoo 2", "fix the module")),
    ("x = 1 / 0\n", ("ZeroDivisionError: division by zero", "broken_law.py:1")),
    ("def f(:\n", ("SyntaxError", "broken_law.py")),
], ids=["missing-module", "ImportError", "ZeroDivisionError", "SyntaxError"])
def test_a_plug_in_that_fails_to_import_is_named_where_it_is_asked_for(install, tmp_path,
                                                                      source, words):
    install("broken_law", source, "[wmrgen.laws]\nbroken = broken_law:Broken\n")
    _one_line(_sim(tmp_path, "broken"), "run.toml: controller.law: plug-in law 'broken' "
              "(broken_law:Broken, package broken-law 0.1) was skipped: import failed",
              "uninstall broken-law", *words)


def test_an_entry_point_naming_no_object_of_its_module_is_named(install, tmp_path):
    install("empty_law", "X = 1\n", "[wmrgen.laws]\nempty = empty_law:Empty\n")
    _one_line(_sim(tmp_path, "empty"), "plug-in law 'empty' (empty_law:Empty", "was skipped: "
              "its module has no such object (AttributeError:", "correct the entry point of "
              "empty-law")


def test_a_broken_plug_in_is_silent_where_it_does_not_matter_and_said_once(install, tmp_path):
    install("broken_law", "x = 1 / 0\n", "[wmrgen.laws]\nbroken = broken_law:Broken\n")
    run = _sim(tmp_path, "bc", name="fine")
    assert run.code == 0 and "broken" not in run.stderr, run.stderr
    keys = [_command(["keys"], tmp_path) for _ in range(2)]
    assert keys[0].code == keys[1].code == 0
    said = [line for line in keys[0].stderr.splitlines() if "broken" in line]
    assert len(said) == 1 and said[0].startswith("wmrgen: warning: plug-in law 'broken'"), \
        keys[0].stderr
    assert "broken" not in keys[1].stderr  # once per process
    other = _sim(tmp_path, "bc_typo", name="typo")
    _one_line(other, "got 'bc_typo'", "skipped plug-ins, `wmrgen keys` says why: broken")


def test_a_duplicate_key_names_the_built_in_that_declared_it_first(install, tmp_path):
    source = HEADER + textwrap.dedent("""
        KD = Parameter("gains.kD", 2.0, "1/s", "my own kD", rule=POSITIVE)

        class Again(Law):
            name = "again"
            description = "declares gains.kD again"
            parameters = (KD,)

            def control(self, c):
                return ca.vertcat(c.p[KD] * c.e[0], 0)
        """)
    install("again_law", source, "[wmrgen.laws]\nagain = again_law:Again\n")
    _one_line(_sim(tmp_path, "again"), "plug-in law 'again' (again_law:Again",
              "parameter gains.kD is already declared by the built-in law 'bflbc'",
              "share its Parameter object")


def _zeta_law(name: str) -> str:
    return HEADER + textwrap.dedent(f"""
        ZETA = Parameter("gains.zeta", 1.0, "1/s", "damping of {name}")

        class Zeta(Law):
            name = "{name}"
            description = "reads gains.zeta"
            parameters = (ZETA,)

            def control(self, c):
                return ca.vertcat(c.p[ZETA] * c.e[0], 0)
        """)


def test_a_duplicate_key_between_two_plug_ins_names_both(install, tmp_path):
    install("zeta_one", _zeta_law("one"), "[wmrgen.laws]\none = zeta_one:Zeta\n", "a")
    install("zeta_two", _zeta_law("two"), "[wmrgen.laws]\ntwo = zeta_two:Zeta\n", "b")
    taken = [name for name in ("one", "two") if name in LAWS.names()]
    assert len(taken) == 1  # the first found keeps the key, whichever that is
    first, second = taken[0], ({"one", "two"} - set(taken)).pop()
    _one_line(_sim(tmp_path, second), f"plug-in law {second!r} (zeta_{second}:Zeta",
              f"parameter gains.zeta is already declared by plug-in law {first!r} "
              f"(zeta_{first}:Zeta, package zeta-{first} 0.1)")


def test_a_taken_name_names_its_holder_and_the_scenarios_of_that_name_say_so(install,
                                                                            tmp_path):
    install("taken_law", _zeta_law("bc"), "[wmrgen.laws]\nmy_bc = taken_law:Zeta\n")
    _one_line(_sim(tmp_path, "my_bc"), "plug-in law 'my_bc' (taken_law:Zeta",
              "the name 'bc' is taken by the built-in law; choose another name")
    runs = [_sim(tmp_path, "bc", name=f"bc{i}") for i in range(2)]
    assert runs[0].code == runs[1].code == 0
    said = runs[0].stderr.splitlines()
    assert len(said) == 1 and said[0].startswith("wmrgen: warning: plug-in law 'my_bc'"), said
    assert "my_bc" not in runs[1].stderr  # once per process
    assert "my_bc" not in _sim(tmp_path, "point", name="other").stderr


# -- a grid axis no cell reads ----------------------------------------------------------------
#: As in test_sweep_grid (the same builds): the paper's circle, sampled, 12 s.
ZOH = Scenario(name="zoh_circle", values={"time.t_end": 12.0, "time.control": "zoh"})


def test_a_grid_axis_no_cell_reads_is_refused_and_one_some_cells_read_is_kept(tmp_path):
    run = _command(["sweep", "scenarios_bc.toml", "--grid", "gains.kD=2,3", "--out", "out"],
                   _bc_file(tmp_path))
    _one_line(run, "the grid axis gains.kD: no cell reads it",
              "the law bc of its cells does not declare it", "law bflbc does",
              "put a law that reads it on the grid too")
    with pytest.raises(ScenarioError, match=r"grid axis plant.tau: no cell reads it \(the plant "
                                            r"kinematic .* plant actuated"):
        wmrgen.sweep(ZOH, grid={"plant.tau": [0.1, 0.2]})
    # bc ignores kD, bflbc reads it: the bc cells repeat along the axis, the bflbc ones not
    result = wmrgen.sweep(ZOH, grid={"controller.law": ["bc", "bflbc"], "gains.kD": [2.0, 4.0]})
    rms = result.metrics["rms_pos_err_last10s"]
    assert [tuple(v) for v in result.values] == [("bc", 2.0), ("bc", 4.0), ("bflbc", 2.0),
                                                 ("bflbc", 4.0)]
    assert rms[0] == rms[1] and rms[2] != rms[3]


def _bc_file(tmp_path):
    (tmp_path / "scenarios_bc.toml").write_text(SCENARIO.format(name="bc_file", law="bc"))
    return tmp_path
