"""The numbers the README's Reliability and tuning sections state are the code's: each
phrase is rebuilt from the constant it quotes and must stand in the README."""

from __future__ import annotations

from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _flat(text: str) -> str:
    return " ".join(text.split())


def _power(value: float) -> str:
    """1e+06 as the README writes it: 1e6."""
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def test_the_reliability_section_states_the_limits_the_code_applies():
    from wmrgen._children import GRACE
    from wmrgen.cli._main import INTERRUPTED, TERMINATED
    from wmrgen.codegen._build import CHECK_RTOL
    from wmrgen.codegen._compiler import SHOWN_LINES
    from wmrgen.model._reference import MOTION_TOLERANCE
    from wmrgen.plots._animate import MAX_FRAMES
    from wmrgen.plots._style import DRAWN_CHARS
    from wmrgen.scenario._load import MAX_FILE_BYTES
    from wmrgen.sim._run_folder import MAX_SIGNAL
    from wmrgen.sim._sweep_spec import MAX_CELLS
    from wmrgen.verify._verify import MAX_BOUND

    text = _flat(README)
    for phrase in (f"at most {MAX_FILE_BYTES >> 20} MiB",
                   f"more than {MAX_CELLS:,} cells".replace(",", " "),
                   f"more than {MAX_FRAMES:,} frames".replace(",", " "),
                   f"verify boxes beyond {_power(MAX_BOUND)}",
                   f"at most {DRAWN_CHARS} characters long",
                   f"within {_power(MAX_SIGNAL)}",
                   f"first {SHOWN_LINES} lines",
                   f"to {_power(CHECK_RTOL)} of max(1, |value|)",
                   f"SIGKILL after {GRACE:g} s",
                   f"status {TERMINATED} (Ctrl-C: {INTERRUPTED})",
                   f"within {MOTION_TOLERANCE:.0%}".replace("%", " %")):
        assert phrase in text, phrase


def test_the_tuning_section_states_the_rules_the_code_applies():
    from wmrgen._metrics import DIVERGENCE_FACTOR
    from wmrgen.tuning import DEFAULT_COST, SETTLE_WINDOW
    from wmrgen.tuning._tune import MAX_ITER

    text = _flat(README)
    for phrase in (f"default `{DEFAULT_COST}`", f"over the last {SETTLE_WINDOW:g} s",
                   f"within {DIVERGENCE_FACTOR:g} times their scales",
                   f"its {MAX_ITER} iterations"):
        assert phrase in text, phrase
