"""The template files of generated text (``templates/*.in``), rendered from a context.

Placeholders are ``@name@`` (the configure-file convention of C build tools,
so C braces and Make's ``$(...)`` need no escaping); ``@@`` is a literal ``@``.
A block of whole lines between ``@each name@`` and ``@end@`` is rendered once
per item of the list ``context[name]`` (each item a dict, its keys added to the
context); blocks do not nest. A placeholder without a value is an error, never
an empty hole in the output; every value is substituted once (text it brings is
not read for placeholders again).
"""

from __future__ import annotations

import re
import string
from importlib.resources import files


class _Template(string.Template):
    delimiter = "@"
    pattern = r"""
    @(?:
      (?P<escaped>@) |
      (?P<named>[a-z_][a-z0-9_]*)@ |
      (?P<braced>(?!)) |
      (?P<invalid>)
    )"""


#: One repeated block: its list's name and its body (whole lines).
_BLOCK = re.compile(r"^@each (?P<name>[a-z_][a-z0-9_]*)@\n(?P<body>.*?)^@end@\n",
                    re.MULTILINE | re.DOTALL)


def text_of(template: str) -> str:
    """The text of ``templates/<template>``, unrendered."""
    return (files(__package__) / "templates" / template).read_text()


def render(template: str, **context) -> str:
    """Template ``templates/<template>`` with every ``@key@`` replaced by ``context[key]``
    and every ``@each key@`` block repeated for the items of ``context[key]``."""
    return fill(text_of(template), context)


def fill(text: str, context: dict) -> str:
    """``text`` rendered from ``context`` (the syntax of the module docstring)."""
    pieces, start = [], 0
    for block in _BLOCK.finditer(text):
        pieces.append(_substitute(text[start:block.start()], context))
        body = block["body"]
        if "\n@each " in "\n" + body:
            raise ValueError(f"@each {block['name']}@ holds another block: blocks do not nest")
        pieces += [_substitute(body, {**context, **item}) for item in context[block["name"]]]
        start = block.end()
    pieces.append(_substitute(text[start:], context))
    return "".join(pieces)


def _substitute(text: str, context: dict) -> str:
    values = {k: str(v) for k, v in context.items() if not isinstance(v, (list, tuple))}
    return _Template(text).substitute(values)


def c_double(value: float) -> str:
    """Finite ``value`` as a C double literal that reads back to the same double."""
    text = repr(float(value))
    return text if ("." in text or "e" in text) else text + ".0"
