"""index.md and a static index.html: first a summary per scene (verdicts, the speed-vs-accuracy
chart, the error pictures of the winner and the reference), then the contents with anchors,
then the details (time to reach, every variant's error pictures, the 3-D viewer, all charts,
the tables, the provenance, the runs).

The page works opened from disk: relative links only, inline CSS, scripts by `<script src>`
(never modules or fetch(), which Chromium refuses from file://). Every image carries its
natural width and height and is shown unscaled at a 1400 px window (the page is 1360 px wide,
charts are 660 px, two to a row).
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field

from ablations.report.charts import Chart
from ablations.report.summary import SceneSummary, fmt_stat, headline
from ablations.report.tables import Block, to_html, to_markdown

__all__ = ["TablePage", "Image", "PictureCard", "SceneSection", "Viewer", "Page"]
__all__ += ["to_index_markdown", "to_index_html", "anchor"]


@dataclass(frozen=True)
class TablePage:
    name: str
    note: str
    blocks: tuple[Block, ...]
    markdown: str  # the table file's Markdown (embedded in index.md)
    files: tuple[str, ...]  # relative paths: .md, .tex, .csv


@dataclass(frozen=True)
class Image:
    path: str  # relative PNG path
    width: int  # natural size, pixels
    height: int


@dataclass(frozen=True)
class PictureCard:
    variant: str
    image: Image
    caption: str  # run, seed, chamfer, F1, which meshes the distances were measured against


@dataclass(frozen=True)
class SceneSection:
    key: str
    label: str
    summary: SceneSummary
    charts: tuple[tuple[Chart, Image], ...]  # this scene's charts, the geometry chart first
    cards: tuple[PictureCard, ...]  # one per variant with a picture, matrix order
    gt_card: Image | None
    time_to: Block | None
    pixel: float | None  # one pixel's footprint at the cameras' distance, scene units


@dataclass(frozen=True)
class Viewer:
    config: dict | None  # window.SURFBENCH_VIEWER (None: no viewer)
    scripts: tuple[str, ...]  # relative paths of three.js and the viewer
    message: str  # why there is no viewer, or what it shows


@dataclass(frozen=True)
class Page:
    title: str
    description: str
    first_screen: tuple[str, ...]  # lines under the title: runs, revisions, date
    provenance: tuple[tuple[str, str], ...]
    verdict_rule: str
    scenes: tuple[SceneSection, ...]
    tables: tuple[TablePage, ...]
    viewer: Viewer
    runs: tuple[dict[str, str], ...]  # variant, scene, seed, status, reason, wall, link
    time_to_note: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)  # what the build could not do
    claims_html: tuple[str, ...] = ()  # the claims section (ablations/report/claims.py)
    claims_md: str = ""


_RUN_COLS = ("variant", "scene", "seed", "status", "wall", "reason")


def anchor(kind: str, key: str) -> str:
    """The id of a section: "scene-csg-object", "table-main", …"""
    safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in key)
    return f"{kind}-{safe}"


def _verdict_rows(s: SceneSummary) -> list[list[str]]:
    fmt = s.metric.fmt
    rows = []
    for i, v in enumerate(s.rows, start=1):
        delta = "ref" if v.verdict == "reference" else (
            "—" if v.delta_pct is None else f"{v.delta_pct:+.1f} %"
        )  # fmt: skip
        rows.append([
            str(i), v.variant, fmt_stat(v.stat, fmt), delta, v.verdict, fmt_stat(v.f1, ".3f"),
            fmt_stat(v.train_s, ".0f"), f"{v.fails}/{v.runs}",
        ])  # fmt: skip
    return rows


def _verdict_header(s: SceneSummary) -> list[str]:
    m = s.metric
    return ["#", "variant", f"{m.label} {m.arrow}", "Δ", "verdict", "F1 ↑", "train (s)", "fail"]


def _contents(page: Page) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(anchor, title, [(anchor, title)]) of the page's sections."""
    scenes = [(anchor("scene", s.key), s.label) for s in page.scenes]
    pics = [(anchor("pictures", s.key), s.label) for s in page.scenes if s.cards]
    charts = [(anchor("charts", s.key), s.label) for s in page.scenes if s.charts]
    tables = [(anchor("table", t.name), t.name) for t in page.tables]
    out = [("summary", "Summary per scene", scenes)]
    if page.claims_html:
        out.append(("claims", "Claims of the papers", []))
    if pics:
        out.append(("pictures", "Error pictures of every variant", pics))
    out.append(("viewer", "3-D viewer", []))
    if charts:
        out.append(("charts", "Charts", charts))
    out += [("tables", "Tables", tables), ("provenance", "Provenance", []), ("runs", "Runs", [])]
    return out


# --- Markdown --------------------------------------------------------------------------------


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return out + [""]


def to_index_markdown(page: Page) -> str:
    out = [f"# {page.title}", "", page.description, ""]
    out += [f"- {line}" for line in page.first_screen] + [""]
    out += ["## Summary per scene", "", page.verdict_rule, ""]
    for s in page.scenes:
        out += [f"### {s.label}", "", headline(s.summary), ""]
        out += _md_table(_verdict_header(s.summary), _verdict_rows(s.summary))
        for c, img in s.charts[:1]:
            out += [f"![{c.title}]({img.path})", "", c.caption, ""]
        if s.time_to:
            out += to_markdown([s.time_to], "", "").split("\n")[4:]
        for card in _summary_cards(s):
            out += [f"![{card.caption}]({card.image.path})", "", card.caption, ""]
    if page.claims_md:
        out += [page.claims_md, ""]
    out += ["## Contents", ""]
    for a, title, subs in _contents(page):
        out.append(f"- [{title}](#{a})")
        out += [f"  - [{t}](#{sa})" for sa, t in subs]
    out.append("")
    for s in page.scenes:
        if s.cards:
            out += [f"## Error pictures: {s.label}", ""]
            if s.gt_card:
                out += [f"![ground truth]({s.gt_card.path})", ""]
            for card in s.cards:
                out += [f"![{card.caption}]({card.image.path})", "", card.caption, ""]
    out += ["## 3-D viewer", "", page.viewer.message + " (open index.html)", ""]
    for s in page.scenes:
        if s.charts:
            out += [f"## Charts: {s.label}", ""]
            for c, img in s.charts:
                out += [f"### {c.title}", "", f"![{c.title}]({img.path}) ([SVG]({c.stem}.svg))"]
                out += ["", c.caption, ""]
    for t in page.tables:
        files = ", ".join(f"[{f.rsplit('.', 1)[-1]}]({f})" for f in t.files)
        out += [t.markdown.rstrip(), "", f"Files: {files}", ""]
    out += ["## Provenance", ""] + [f"- {k}: {v}" for k, v in page.provenance] + [""]
    out += [f"- {n}" for n in page.notes] + ([""] if page.notes else [])
    out += ["## Runs", "", "| " + " | ".join(_RUN_COLS) + " | folder |", "|---" * 7 + "|"]
    for r in page.runs:
        link = f"[{r['link']}]({r['link']})" if r["link"] else ""
        cells = [r[c].replace("|", "\\|") for c in _RUN_COLS]
        out.append("| " + " | ".join(cells) + f" | {link} |")
    return "\n".join(out) + "\n"


def _summary_cards(s: SceneSection) -> list[PictureCard]:
    """The reference's and the winner's cards (one when they are the same variant)."""
    want = [v.variant for v in (s.summary.reference, s.summary.winner) if v is not None]
    return [c for vid in dict.fromkeys(want) for c in s.cards if c.variant == vid]


# --- HTML ------------------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, sans-serif; margin: 1em auto; max-width: 1360px; color: #222;
       padding: 0 12px; line-height: 1.35; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 2px solid #ccc; margin-top: 2em; }
h3 { margin-top: 1.4em; }
.lede { color: #444; max-width: 75em; }
.first { background: #f4f6fa; border: 1px solid #d8dde8; padding: 0.5em 1em; }
.first li { margin: 0.15em 0; } .warn { color: #9a3b00; font-weight: 600; }
nav.jump a { margin-right: 1em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border-bottom: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child, tbody th { text-align: left; }
thead th { border-bottom: 2px solid #888; }
table.verdicts td:nth-child(2), table.verdicts td:nth-child(5),
table.verdicts th:nth-child(2), table.verdicts th:nth-child(5) { text-align: left; }
.scroll { overflow-x: auto; max-width: 100%; }
table.results td { white-space: nowrap; }
tr.winner td { background: #eef7ee; } tr.reference td { background: #f3f3f3; }
figure { margin: 0 0 1em; } figcaption { font-size: 0.85em; color: #444; max-width: 660px; }
img { border: 1px solid #eee; max-width: none; }
.grid { display: flex; flex-wrap: wrap; gap: 12px 16px; align-items: flex-start; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
dt { font-weight: 600; }
.runs td { text-align: left; }
#viewer .views { display: flex; gap: 16px; } #viewer canvas { border: 1px solid #ccc; }
#viewer select { font-size: 1em; max-width: 100%; }
.viewer-status { font-size: 0.9em; color: #333; }
"""


def _img(image: Image, alt: str) -> str:
    e = html.escape
    return (
        f'<img src="{e(image.path)}" width="{image.width}" height="{image.height}" alt="{e(alt)}">'
    )


def _figure(image: Image, caption: str, link: str | None = None) -> str:
    e = html.escape
    more = f' (<a href="{e(link)}">SVG</a>)' if link else ""
    return f"<figure>{_img(image, caption)}<figcaption>{e(caption)}{more}</figcaption></figure>"


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str, marks=()) -> str:
    e = html.escape
    out = [f'<table class="{cls}"><thead><tr>']
    out += [f"<th>{e(h)}</th>" for h in header] + ["</tr></thead><tbody>"]
    for r, mark in zip(rows, list(marks) + [""] * (len(rows) - len(marks))):
        klass = f' class="{mark}"' if mark else ""
        out.append(f"<tr{klass}>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>")
    return "".join(out) + "</tbody></table>"


def _scroll(table: str) -> str:
    """A wide table scrolls inside its box instead of widening the page."""
    return f'<div class="scroll">{table}</div>'


def _scene_summary(s: SceneSection) -> list[str]:
    e = html.escape
    summ = s.summary
    marks = [
        "winner" if summ.winner and v.variant == summ.winner.variant
        else "reference" if v.verdict == "reference" else ""
        for v in summ.rows
    ]  # fmt: skip
    out = [f'<section id="{anchor("scene", s.key)}"><h3>{e(s.label)}</h3>']
    out.append(f"<p><strong>{e(headline(summ))}</strong></p>")
    table = _html_table(_verdict_header(summ), _verdict_rows(summ), "verdicts", marks)
    out.append(f'<div class="grid"><div>{table}</div>')
    for c, img in s.charts[:1]:
        out.append(_figure(img, c.caption))
    out.append("</div>")
    if s.time_to:
        note = f'{e(s.time_to.title)} (<a href="#{anchor("table", "time_to")}">how</a>)'
        out += [f"<p>{note}</p>", _scroll(to_html(s.time_to))]
    cards = _summary_cards(s)
    if cards:
        out.append('<div class="grid">')
        out += [_figure(c.image, c.caption) for c in cards]
        out.append("</div>")
        out.append(
            f'<p><a href="#{anchor("pictures", s.key)}">Error pictures of every variant</a> · '
            f'<a href="#{anchor("charts", s.key)}">all charts</a> · '
            f'<a href="#viewer">3-D viewer</a></p>'
        )
    return out + ["</section>"]


def _first_screen(page: Page) -> list[str]:
    e = html.escape
    items = []
    for line in page.first_screen:
        warn = ' class="warn"' if line.startswith("Note:") else ""
        items.append(f"<li{warn}>{e(line)}</li>")
    jumps = " ".join(f'<a href="#{anchor("scene", s.key)}">{e(s.label)}</a>' for s in page.scenes)
    return [
        f'<div class="first"><ul>{"".join(items)}</ul>',
        f'<nav class="jump">Scenes: {jumps} <a href="#contents">Contents</a></nav></div>',
    ]


def _contents_html(page: Page) -> list[str]:
    e = html.escape
    out = ['<nav id="contents"><h2>Contents</h2><ol>']
    for a, title, subs in _contents(page):
        sub = "".join(f'<li><a href="#{sa}">{e(t)}</a></li>' for sa, t in subs)
        out.append(f'<li><a href="#{a}">{e(title)}</a>' + (f"<ul>{sub}</ul>" if sub else ""))
    return out + ["</ol></nav>"]


def _details(page: Page) -> list[str]:
    e = html.escape
    out = []
    if any(s.cards for s in page.scenes):
        out.append('<section id="pictures"><h2>Error pictures of every variant</h2>')
        for s in page.scenes:
            if not s.cards:
                continue
            px = f" One pixel at the cameras' distance: {s.pixel:.4f}." if s.pixel else ""
            out += [f'<h3 id="{anchor("pictures", s.key)}">{e(s.label)}</h3>', f"<p>{e(px)}</p>"]
            out.append('<div class="grid">')
            if s.gt_card:
                out.append(_figure(s.gt_card, "ground truth, normal-shaded"))
            out += [_figure(c.image, c.caption) for c in s.cards]
            out.append("</div>")
        out.append("</section>")
    out += _viewer(page.viewer)
    if any(s.charts for s in page.scenes):
        out.append('<section id="charts"><h2>Charts</h2>')
        for s in page.scenes:
            if not s.charts:
                continue
            out += [f'<h3 id="{anchor("charts", s.key)}">{e(s.label)}</h3>', '<div class="grid">']
            out += [_figure(img, f"{c.title}. {c.caption}", f"{c.stem}.svg") for c, img in s.charts]
            out.append("</div>")
        out.append("</section>")
    out.append('<section id="tables"><h2>Tables</h2>')
    for t in page.tables:
        links = " · ".join(f'<a href="{e(f)}">{e(f)}</a>' for f in t.files)
        out += [f'<h3 id="{anchor("table", t.name)}">Table: {e(t.name)}</h3>']
        out += [f"<p>{e(t.note)}</p>", f"<p>{links}</p>"]
        for b in t.blocks:
            out += [f"<h4>{e(b.title)}</h4>", _scroll(to_html(b))]
    return out + ["</section>"]


def _viewer(v: Viewer) -> list[str]:
    e = html.escape
    out = ['<section id="viewer"><h2>3-D viewer</h2>', f"<p>{e(v.message)}</p>"]
    if v.config is None:
        return out + ["</section>"]
    out += [
        '<p><label>Run: <select aria-label="run"></select></label></p>',
        '<div class="views"><figure><canvas width="640" height="480"></canvas>',
        "<figcaption>the run's preview, coloured by its distance to the GT (accuracy)",
        '</figcaption></figure><figure><canvas width="640" height="480"></canvas>',
        "<figcaption>the GT, coloured by its distance to the run (completeness)</figcaption>",
        '</figure></div><p class="viewer-status">the viewer needs JavaScript</p>',
    ]
    cfg = json.dumps(v.config, sort_keys=True, separators=(",", ":")).replace("</", "<\\/")
    out.append(f"<script>window.SURFBENCH_VIEWER = {cfg};</script>")
    out += [f'<script src="{e(src)}"></script>' for src in v.scripts]
    return out + ["</section>"]


def to_index_html(page: Page) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(page.title)}</title><style>{_CSS}</style></head>",
        f'<body><h1>{e(page.title)}</h1><p class="lede">{e(page.description)}</p>',
    ]
    out += _first_screen(page)
    out += ['<section id="summary"><h2>Summary per scene</h2>', f"<p>{e(page.verdict_rule)}</p>"]
    for s in page.scenes:
        out += _scene_summary(s)
    out.append("</section>")
    out += list(page.claims_html)
    out += _contents_html(page)
    out += _details(page)
    out += ['<section id="provenance"><h2>Provenance</h2><dl>']
    out += [f"<dt>{e(k)}</dt><dd>{e(v)}</dd>" for k, v in page.provenance] + ["</dl>"]
    out += [f"<p>{e(n)}</p>" for n in page.notes] + ["</section>"]
    out += ['<section id="runs"><h2>Runs</h2><div class="scroll"><table class="runs"><thead><tr>']
    out += [f"<th>{c}</th>" for c in (*_RUN_COLS, "folder")] + ["</tr></thead><tbody>"]
    for r in page.runs:
        link = f'<a href="{e(r["link"])}">{e(r["link"])}</a>' if r["link"] else ""
        out.append(
            "<tr>" + "".join(f"<td>{e(r[c])}</td>" for c in _RUN_COLS) + f"<td>{link}</td></tr>"
        )
    out += ["</tbody></table></div></section>", "</body></html>"]
    return "\n".join(out) + "\n"
