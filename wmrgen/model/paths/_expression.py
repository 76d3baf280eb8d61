"""Reference-path coordinates written as text, e.g. ``path.x = "15 - 2*cos(t + pi/2)"``.

A whitelist grammar, read by a tokenizer and a recursive-descent parser; the
text is never handed to Python. Anything outside the grammar is refused with
the column of the fault::

    expression := term (("+" | "-") term)*
    term       := unary (("*" | "/") unary)*
    unary      := ("-" | "+")* power
    power      := primary ("**" unary)*          right-associative
    primary    := number | "t" | "pi" | "(" expression ")" | function "(" arguments ")"

so ``-t**2`` is ``-(t**2)``, ``2**-1`` is allowed and ``2**3**2`` is ``2**9``.
The parser emits a postfix program (plain data); :meth:`Expression.build` runs
it on a CasADi time symbol, so the result is a smooth graph that AD can
differentiate (no operations beyond those written).
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca

from ...errors import ExpressionError

#: Longest accepted text [characters]: a hand-written coordinate fits in a few
#: lines; the cap bounds parse time and the size of the generated C.
MAX_LENGTH = 1000
#: Deepest accepted nesting of parentheses and calls: far beyond hand-written
#: formulas, and keeps the parser (about 6 frames a level) clear of Python's
#: recursion limit.
MAX_DEPTH = 50

#: The callable names: name -> (number of arguments, CasADi function).
FUNCTIONS = {
    "sin": (1, ca.sin), "cos": (1, ca.cos), "tan": (1, ca.tan),
    "exp": (1, ca.exp), "log": (1, ca.log), "sqrt": (1, ca.sqrt),
    "tanh": (1, ca.tanh), "sinh": (1, ca.sinh), "cosh": (1, ca.cosh),
    "atan": (1, ca.atan), "atan2": (2, ca.atan2),
}
_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul,
           "/": operator.truediv, "**": operator.pow}
_NAMES = "t, pi and the functions " + ", ".join(FUNCTIONS)

_TOKEN = r"""(?P<space>[ \t]+)
 | (?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[\w.]*)
 | (?P<name>[A-Za-z_]\w*)
 | (?P<op>\*\*|[-+*/(),])
 | (?P<other>.)"""
_DECIMAL = r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_REFUSED = {
    "'": "quotes are not allowed: an expression holds no strings",
    '"': "quotes are not allowed: an expression holds no strings",
    "[": "subscripts ('[') are not allowed", "]": "subscripts (']') are not allowed",
    ".": "'.' is allowed only inside a number such as 0.5: no attribute access",
    "=": "'=' is not allowed: no keyword arguments, assignments or comparisons",
    "^": "'^' is not allowed: write powers as **",
}


class _Token(NamedTuple):
    kind: str  # "number", "name", "end" or the operator itself ("**", "(", ...)
    text: str
    column: int

    def describe(self) -> str:
        return {"end": "the end of the expression",
                "number": f"number {self.text}"}.get(self.kind, f"'{self.text}'")


def _tokens(text: str, key: str) -> Iterator[_Token]:
    """Tokens of ``text`` left to right, lazily, so the leftmost fault is reported."""
    for match in re.finditer(_TOKEN, text, re.VERBOSE | re.ASCII | re.DOTALL):
        kind, word, column = match.lastgroup, match.group(), match.start() + 1
        if kind == "number" and not re.fullmatch(_DECIMAL, word):
            raise ExpressionError(key, column, f"malformed number '{word}': write decimals "
                                  "such as 2, 0.5 or 1e-3 (no hex, no '_', and 2*t, not 2t)")
        if kind == "number" and math.isinf(float(word)):
            raise ExpressionError(key, column, f"the number {word} overflows a double")
        if kind == "other":
            raise ExpressionError(key, column, _REFUSED.get(word, f"character {word!r} is "
                                                            "not allowed"))
        if kind != "space":
            yield _Token(word if kind == "op" else kind, word, column)
    yield _Token("end", "", len(text) + 1)


class _Parser:
    """One method per precedence level; each appends its postfix program to ``code``."""

    def __init__(self, text: str, key: str):
        self.key, self.code, self.depth = key, [], 0
        self._tokens = _tokens(text, key)
        self.previous, self.token = None, next(self._tokens)

    def fail(self, column: int, reason: str):
        raise ExpressionError(self.key, column, reason)

    def advance(self) -> _Token:
        # past the end, the exhausted tokenizer gives back the "end" token
        self.previous, self.token = self.token, next(self._tokens, self.token)
        return self.previous

    def whole(self) -> tuple:
        self.expression()
        if self.token.kind == ")":
            self.fail(self.token.column, "unbalanced ')': there is no '(' to close")
        if self.token.kind != "end":
            self.fail(self.token.column, f"unexpected {self.token.describe()} after a "
                                         "complete expression")
        return tuple(self.code)

    def expression(self):
        self.term()
        while self.token.kind in ("+", "-"):
            op = self.advance().kind
            self.term()
            self.code.append((op, None))

    def term(self):
        self.unary()
        while self.token.kind in ("*", "/"):
            op = self.advance().kind
            self.unary()
            self.code.append((op, None))

    def signs(self) -> bool:
        """Consume leading signs (a loop, not recursion); True if they negate."""
        negative = False
        while self.token.kind in ("+", "-"):
            negative ^= self.advance().kind == "-"
        return negative

    def unary(self):
        negative = self.signs()
        self.power()
        if negative:
            self.code.append(("neg", None))

    def power(self):
        """``a ** -b ** c`` is ``a ** (-(b ** c))``: operands are emitted left to
        right, the operators folded from the right (no recursion per ``**``)."""
        self.primary()
        negations = []
        while self.token.kind == "**":
            self.advance()
            negations.append(self.signs())
            self.primary()
        for negative in reversed(negations):
            self.code.extend([("neg", None)] * negative + [("**", None)])

    def primary(self):
        before, token = self.previous, self.advance()
        # The token after a name is read first, so `t.real`, `os.system` and
        # `sin(x=t)` are refused for the '.' or '=' rather than for the name.
        if token.kind == "number":
            self.code.append(("number", float(token.text)))
        elif token.kind == "(":
            self.open(token)
            self.expression()
            self.close(token, f"expected ')' to close the '(' at column {token.column}")
        elif token.text == "t":
            self.code.append(("t", None))
        elif token.text == "pi":
            self.code.append(("number", math.pi))
        elif token.text in FUNCTIONS:
            self.call(token)
        elif token.kind == "name":
            hint = " (Euler's number is exp(1))" if token.text == "e" else ""
            self.fail(token.column, f"unknown name '{token.text}'{hint}: the names are {_NAMES}")
        else:
            where = f"after '{before.text}'" if before else "at the start"
            self.fail(token.column, "expected a number, t, pi, a function call or '(' "
                                    f"{where}, found {token.describe()}")

    def call(self, name: _Token):
        arity, _ = FUNCTIONS[name.text]
        if self.token.kind != "(":
            self.fail(name.column, f"'{name.text}' is a function: call it as {name.text}(...)")
        opening = self.advance()
        self.open(opening)
        count = 0
        if self.token.kind != ")":
            while True:
                self.expression()
                count += 1
                if self.token.kind != ",":
                    break
                self.advance()
                if count == arity:
                    self.fail(self.token.column, f"too many arguments: {name.text} takes "
                                                 f"exactly {arity}")
        if self.token.kind == ")" and count < arity:
            self.fail(self.token.column, f"too few arguments: {name.text} takes exactly "
                                         f"{arity}, got {count}")
        self.close(opening, f"expected ',' or ')' in the call of {name.text} at column "
                            f"{name.column}")
        self.code.append(("call", name.text))

    def open(self, token: _Token):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(token.column, f"nested deeper than MAX_DEPTH = {MAX_DEPTH} levels of "
                                    "parentheses and calls")

    def close(self, opening: _Token, expected: str):
        if self.token.kind != ")":
            self.fail(self.token.column, f"{expected}, found {self.token.describe()}")
        self.advance()
        self.depth -= 1


@dataclass(frozen=True)
class Expression:
    """A parsed coordinate: its ``text`` and the postfix ``program`` read from it."""

    text: str
    program: tuple = field(repr=False, compare=False)

    def build(self, t: ca.SX) -> ca.SX:
        """The expression as a 1x1 SX with ``t`` (a 1x1 SX, [s]) as the time."""
        stack = []
        for op, argument in self.program:
            if op == "number":
                stack.append(ca.SX(argument))
            elif op == "t":
                stack.append(t)
            elif op == "neg":
                stack.append(-stack.pop())
            elif op == "call":
                arity, function = FUNCTIONS[argument]
                arguments = stack[len(stack) - arity:]
                del stack[len(stack) - arity:]
                stack.append(function(*arguments))
            else:
                right = stack.pop()
                stack.append(_BINARY[op](stack.pop(), right))
        (result,) = stack
        return ca.SX(result)


def parse(text: str, key: str) -> Expression:
    """Check ``text`` against the grammar of this module and parse it.

    ``key`` names the scenario key (e.g. ``"path.x"``) for the error. Raises
    :class:`ExpressionError` for anything outside the grammar, empty text,
    unbalanced parentheses, more than MAX_LENGTH characters or nesting deeper
    than MAX_DEPTH.
    """
    if not isinstance(text, str):
        raise TypeError(f"{key}: an expression is a string, not {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(key, MAX_LENGTH + 1, f"the expression is {len(text)} characters "
                                                   f"long; MAX_LENGTH = {MAX_LENGTH}")
    if not text.strip(" \t"):
        raise ExpressionError(key, 1, "the expression is empty")
    return Expression(text, _Parser(text, key).whole())
