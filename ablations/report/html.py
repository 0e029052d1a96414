"""index.md and a static index.html tying tables, charts and pictures together.

The page works opened from disk: relative links only, inline CSS, no external CSS/JS. A small
inline script marks <body data-images-loaded="ok/total"> once the page has loaded, so a headless
browser test can check that every image decoded.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass

from ablations.report.charts import Chart
from ablations.report.tables import Block, to_html

__all__ = ["TablePage", "Page", "to_index_markdown", "to_index_html"]


@dataclass(frozen=True)
class TablePage:
    name: str
    note: str
    blocks: tuple[Block, ...]
    markdown: str  # the table file's Markdown (embedded in index.md)
    files: tuple[str, ...]  # relative paths: .md, .tex, .csv


@dataclass(frozen=True)
class Page:
    title: str
    description: str
    provenance: tuple[tuple[str, str], ...]
    tables: tuple[TablePage, ...]
    charts: tuple[Chart, ...]
    pictures: tuple[tuple[str, str], ...]  # (scene label, relative PNG path)
    runs: tuple[dict[str, str], ...]  # variant, scene, seed, status, reason, wall, link


_RUN_COLS = ("variant", "scene", "seed", "status", "wall", "reason")


def to_index_markdown(page: Page) -> str:
    out = [f"# {page.title}", "", page.description, "", "## Provenance", ""]
    out += [f"- {k}: {v}" for k, v in page.provenance] + [""]
    for t in page.tables:
        files = ", ".join(f"[{f.rsplit('.', 1)[-1]}]({f})" for f in t.files)
        out += [t.markdown.rstrip(), "", f"Files: {files}", ""]
    if page.charts:
        out += ["## Charts", ""]
        for c in page.charts:
            out += [f"### {c.title}", "", f"![{c.title}]({c.stem}.png) ([SVG]({c.stem}.svg))", ""]
    if page.pictures:
        out += ["## Pictures", ""]
        for label, path in page.pictures:
            out += [f"### {label}", "", f"![{label}]({path})", ""]
    out += ["## Runs", "", "| " + " | ".join(_RUN_COLS) + " | folder |", "|---" * 7 + "|"]
    for r in page.runs:
        link = f"[{r['link']}]({r['link']})" if r["link"] else ""
        cells = [r[c].replace("|", "\\|") for c in _RUN_COLS]
        out.append("| " + " | ".join(cells) + f" | {link} |")
    return "\n".join(out) + "\n"


_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border-bottom: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; }
th:first-child, tbody th { text-align: left; }
thead th { border-bottom: 2px solid #888; }
img { max-width: 100%; border: 1px solid #eee; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
dt { font-weight: 600; }
.runs td { text-align: left; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-loaded', ok + '/' + imgs.length);
});
"""


def to_index_html(page: Page) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(page.title)}</title><style>{_CSS}</style></head>",
        f"<body><h1>{e(page.title)}</h1><p>{e(page.description)}</p>",
        "<h2>Provenance</h2><dl>",
    ]
    out += [f"<dt>{e(k)}</dt><dd>{e(v)}</dd>" for k, v in page.provenance] + ["</dl>"]
    for t in page.tables:
        links = " · ".join(f'<a href="{e(f)}">{e(f)}</a>' for f in t.files)
        out += [f"<h2>Table: {e(t.name)}</h2>", f"<p>{e(t.note)}</p>", f"<p>{links}</p>"]
        for b in t.blocks:
            out += [f"<h3>{e(b.title)}</h3>", to_html(b)]
    out += _figures(page.charts, page.pictures)
    out += ['<h2>Runs</h2><table class="runs"><thead><tr>']
    out += [f"<th>{c}</th>" for c in (*_RUN_COLS, "folder")] + ["</tr></thead><tbody>"]
    for r in page.runs:
        link = f'<a href="{e(r["link"])}">{e(r["link"])}</a>' if r["link"] else ""
        out.append(
            "<tr>" + "".join(f"<td>{e(r[c])}</td>" for c in _RUN_COLS) + f"<td>{link}</td></tr>"
        )
    out += ["</tbody></table>", f"<script>{_SCRIPT}</script>", "</body></html>"]
    return "\n".join(out) + "\n"


def _figures(charts: Sequence[Chart], pictures: Sequence[tuple[str, str]]) -> list[str]:
    e = html.escape
    out = []
    if charts:
        out.append("<h2>Charts</h2>")
        for c in charts:
            out += [
                f"<h3>{e(c.title)}</h3>",
                f'<p><img src="{e(c.stem)}.png" alt="{e(c.title)}"><br>',
                f'<a href="{e(c.stem)}.svg">SVG</a></p>',
            ]
    if pictures:
        out.append("<h2>Pictures</h2>")
        for label, path in pictures:
            out += [f"<h3>{e(label)}</h3>", f'<p><img src="{e(path)}" alt="{e(label)}"></p>']
    return out
