"""The template files of generated text (``templates/*.in``), rendered from a context.

Placeholders are ``@name@`` (the configure-file convention of C build tools,
so C braces and Make's ``$(...)`` need no escaping); ``@@`` is a literal ``@``.
A placeholder without a value is an error, never an empty hole in the output.
"""

from __future__ import annotations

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


def render(template: str, **context) -> str:
    """Template ``templates/<template>`` with every ``@key@`` replaced by ``context[key]``."""
    text = (files(__package__) / "templates" / template).read_text()
    return _Template(text).substitute({k: str(v) for k, v in context.items()})
