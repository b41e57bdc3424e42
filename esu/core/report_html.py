"""Building blocks of the toolkit's self-contained HTML reports (identification, replay).

Every string a caller passes in as text (run names, file names, notes, table cells) is
HTML-escaped here; figures are embedded as base64 PNG and also written as PNG files whose
names come from :func:`slug`, never from raw user strings.
"""

from __future__ import annotations

import base64
import html
import io
import re
from pathlib import Path
from typing import Any, Sequence

__all__ = ["CSS", "slug", "png", "table", "document"]

CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:13px}
th,td{border:1px solid #bbb;padding:3px 7px;text-align:right}
th{background:#eee} td:first-child{text-align:left}
td.pass{background:#d6f5d6;font-weight:bold} td.fail{background:#f7d0d0;font-weight:bold}
img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}
.note{color:#555;font-size:13px}
ul.headline li{font-weight:bold;margin:0.3em 0} li.pass{color:#1a7f1a} li.fail{color:#b00000}
"""


def slug(name: str, default: str = "run") -> str:
    """A file-name-safe form of ``name``: ASCII letters, digits, ``_ . -`` only, no leading dot.

    >>> slug("../ident $\\\\foo$ <b>.mcap")
    'ident_foo_b_.mcap'
    """
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.") or default


def png(fig: Any, path: Path, dpi: int = 90) -> str:
    """Save the matplotlib figure ``fig`` as PNG to ``path`` and return the same bytes base64-encoded
    (for ``<img src>``). A figure made with pyplot stays open: the caller closes it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": 1})
    data = buf.getvalue()
    Path(path).write_bytes(data)
    return base64.b64encode(data).decode("ascii")


def table(head: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    """An HTML table of text cells (escaped); cells reading ``pass`` / ``fail`` are coloured."""
    e = html.escape
    out = [f'<table class="{e(cls)}"><tr>' + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"]
    for row in rows:
        cells = []
        for c in row:
            klass = ' class="fail"' if c == "fail" else (' class="pass"' if c == "pass" else "")
            cells.append(f"<td{klass}>{e(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def document(title: str, body: Sequence[str]) -> str:
    """A whole HTML page: ``title`` (escaped) and the already-built ``body`` parts."""
    e = html.escape
    return "\n".join([f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title>"
                      f"<style>{CSS}</style></head><body>", f"<h1>{e(title)}</h1>", *body, "</body></html>"])
