"""Showing strings that come from users (file, log, run and model names) verbatim.

Matplotlib reads a pair of ``$`` in any text as mathtext: a title such as ``run $\\foo$`` fails
to draw ("Unknown symbol"), and ``$x$`` would not show as typed. :func:`mpl_literal` escapes
the dollar signs so the text is drawn exactly as given.
"""

from __future__ import annotations

__all__ = ["mpl_literal"]


def mpl_literal(text: object) -> str:
    """``text`` as a string matplotlib draws verbatim (every ``$`` escaped as ``\\$``)."""
    return str(text).replace("$", r"\$")
