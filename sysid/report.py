"""The identification report of ``esu identify --report DIR``: one HTML page plus the PNGs.

``report.html`` is self-contained (figures embedded) and escapes every string that comes from
outside (file names, warnings); the PNG file names are built from :func:`esu.core.report_html.slug`
of the log's name, so no name can reach a path. ``report.md`` is a short Markdown summary of
the same modes tables with the names escaped.
"""

from __future__ import annotations

import html
import math
import re
from pathlib import Path
from typing import Any, Sequence

from esu.core.dofs import DOFS
from esu.core.report_html import document, png, slug, table

__all__ = ["write_report", "markdown_text"]

_UNITS = {"tau": "m/N", "phi": "rad/(N m)"}


def _pm(v: float, s: float | None, digits: int = 4) -> str:
    text = format(v, f".{digits}g")
    return text + (f" ± {s:.2g}" if s is not None and math.isfinite(s) else "")


def _mode_rows(pid: Any) -> list[list[str]]:
    rows = []
    for dof in DOFS:
        m = pid.model_.dof(dof)
        p = m.platform
        rows.append([dof, "platform", _pm(p.f_hz, p.f_hz_std, 6), _pm(p.zeta, p.zeta_std)])
        for i, r in enumerate(m.robot_pairs):
            rows.append([dof, f"robot pair {i + 1} pole", _pm(r.pole_f_hz, r.pole_f_hz_std, 5),
                         _pm(r.pole_zeta, r.pole_zeta_std)])
            rows.append([dof, f"robot pair {i + 1} zero", _pm(r.zero_f_hz, r.zero_f_hz_std, 5),
                         _pm(r.zero_zeta, r.zero_zeta_std)])
    return rows


def markdown_text(text: str) -> str:
    """``text`` on one line with Markdown's special characters backslash-escaped."""
    one_line = " ".join(str(text).split())
    return re.sub(r"([\\`*_{}\[\]()#+\-.!|<>$~])", r"\\\1", one_line)


def _prefixes(names: Sequence[str]) -> list[str]:
    """PNG name prefix per run: none for one run, else a unique slug of each name."""
    if len(names) == 1:
        return [""]
    out, seen = [], set()
    for k, name in enumerate(names):
        stem = slug(Path(name).stem, default=f"log{k + 1}")
        if stem in seen:
            stem = f"{stem}_{k + 1}"
        seen.add(stem)
        out.append(stem + "_")
    return out


def write_report(directory: str | Path, runs: Sequence[tuple[str, Any]], *, title: str = "Identification report") -> Path:
    """Write ``report.html``, ``report.md`` and the PNGs of each identification into ``directory``.

    Parameters
    ----------
    directory : str or Path
        Created if absent.
    runs : sequence of (str, PlantIdentifier)
        A display name (e.g. the log's file name, shown escaped) and the fitted identifier.
    title : str
        Page title.

    Returns
    -------
    Path
        The HTML file.
    """
    from sysid.figures import bode_figure, coherence_figure, stabilization_figure, validation_figure

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    e = html.escape
    body: list[str] = []
    md = [f"# {markdown_text(title)}", ""]
    head = ["DOF", "mode", "f [Hz]", "ζ [-]"]
    for (name, pid), pre in zip(runs, _prefixes([n for n, _ in runs])):
        rows = _mode_rows(pid)
        body.append(f"<h2>{e(name)}</h2>")
        body.append(table(head, rows, "modes"))
        md += [f"## {markdown_text(name)}", "", "| " + " | ".join(head) + " |", "|---|---|---|---|"]
        md += ["| " + " | ".join(markdown_text(c) for c in r) + " |" for r in rows]
        md.append("")
        for dof in DOFS:
            idf = pid.dof_[dof]
            body.append(f"<h3>{e(dof)}</h3>")
            body.append(f"<p class='note'>order: {e(idf.order_reason_)}</p>")
            for w in idf.warnings_:
                body.append(f"<p class='note'>warning: {e(w)}</p>")
                md.append(f"- {dof} warning: {markdown_text(w)}")
            figs = {
                "bode": bode_figure(idf, title=f"{dof}: FRF ({idf.estimator_}) and fit", unit=_UNITS[dof]),
                "coherence": coherence_figure(idf, title=f"{dof}: coherence"),
                "stabilization": stabilization_figure(idf, title=f"{dof}: stabilization diagram"),
                "validation": validation_figure(idf),
            }
            for fig_name, fig in figs.items():
                fn = f"{pre}{dof}_{fig_name}.png"
                data = png(fig, out / fn, dpi=110)
                body.append(f"<img alt='{e(dof)} {e(fig_name)}' src='data:image/png;base64,{data}'>")
                md.append(f"![{dof} {fig_name}]({fn})")
            md.append(f"- {dof} order: {markdown_text(idf.order_reason_)}")
            md.append("")
    path = out / "report.html"
    path.write_text(document(title, body), encoding="utf-8")
    (out / "report.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    return path
