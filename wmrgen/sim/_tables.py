"""Results as pandas DataFrames (the optional extra ``wmrgen[pandas]``)."""

from __future__ import annotations

from ..errors import MissingExtra

MISSING = "to_pandas() needs pandas: pip install 'wmrgen[pandas]'"


def pandas():
    """The pandas module, or MissingExtra naming the extra."""
    try:
        import pandas
    except ImportError:
        raise MissingExtra(MISSING) from None
    return pandas
