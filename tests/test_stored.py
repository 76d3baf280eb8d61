"""The store of exact results (wmrgen.verify._stored): a result read back equals the
one computed, a second verify computes nothing, a damaged result is computed again,
and an unwritable store only costs time."""

from __future__ import annotations

import pytest
import sympy as sp

from wmrgen.verify import _equilibrium, _identity, _stored, _zero_dynamics
from wmrgen.verify._equilibrium import equilibrium
from wmrgen.verify._error_dynamics import Configuration
from wmrgen.verify._identity import check_identity
from wmrgen.verify._zero_dynamics import heading_offset

#: The paper's law without slip, with r = 1: a proved identity, a heading offset and
#: an equilibrium condition, each through the store.
CONFIG = Configuration(law="bflbc", r=1.0)
BOX = {"v_r": (2.0, 2.0), "w_r": (1.0, 1.0), "theta_d": (-3.2, 3.2)}


def _forget() -> None:
    """Empty the process's own caches, so that only the store can answer."""
    _identity._proof.cache_clear()
    _zero_dynamics._derivation.cache_clear()
    _equilibrium._analysis.cache_clear()


def _everything():
    identity = check_identity(CONFIG)
    heading = heading_offset(Configuration(law="point", r=1.0))
    found = equilibrium(CONFIG, BOX)
    return identity, (heading.offset, heading.derivation, heading.expression), found.as_dict()


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setattr(_stored, "store_root", lambda: tmp_path / "proofs")
    _forget()
    yield tmp_path / "proofs"
    _forget()


def _counting(monkeypatch, module, name: str) -> list:
    calls, real = [], getattr(module, name)
    monkeypatch.setattr(module, name, lambda *a: calls.append(a) or real(*a))
    return calls


def test_a_result_read_back_is_the_one_computed_and_a_second_run_computes_nothing(
        store, monkeypatch):
    cold = _everything()
    written = sorted(p.name for p in store.iterdir())
    assert [n.rsplit("-", 1)[0] for n in written] == [
        "equilibrium-analysis", "equilibrium-rates", "heading", "identity"]
    _forget()
    calls = [_counting(monkeypatch, _identity, "_prove"),
             _counting(monkeypatch, _zero_dynamics, "_zero_dynamics"),
             _counting(monkeypatch, _equilibrium, "_simplified"),
             _counting(monkeypatch, _equilibrium, "_eliminate")]
    warm = _everything()
    assert warm == cold
    assert calls == [[], [], [], []]
    assert isinstance(warm[1][2], sp.Expr) and warm[1][0] == "asin(r*w_r/v_r)"


def test_a_damaged_result_is_computed_again_and_replaced(store, monkeypatch):
    cold = check_identity(CONFIG)
    (path,) = store.glob("identity-*")
    path.write_text("Integer(")  # cut short, as a full disk leaves it
    _forget()
    calls = _counting(monkeypatch, _identity, "_prove")
    assert check_identity(CONFIG) == cold
    assert len(calls) == 1
    assert eval(path.read_text(), vars(sp)) == (cold.proved, cold.remainder)


def test_an_unwritable_store_still_gives_the_result(store, tmp_path, monkeypatch):
    kept = check_identity(CONFIG)
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")  # a file where the store's folder would go
    monkeypatch.setattr(_stored, "store_root", lambda: blocked / "proofs")
    _forget()
    calls = _counting(monkeypatch, _identity, "_prove")
    assert check_identity(CONFIG) == kept
    assert len(calls) == 1 and blocked.read_text() == "not a folder"


def test_other_inputs_are_other_results(store):
    x = sp.Symbol("x", real=True)
    assert _stored.stored("square", lambda e: e**2, x) == x**2
    assert _stored.stored("square", lambda e: e**2, x + 1) == (x + 1)**2
    assert len(list(store.glob("square-*"))) == 2
