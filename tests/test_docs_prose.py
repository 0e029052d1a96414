"""The reference pages state what holds now; dated measurements live in docs/findings.md.

Two checks on docs/*.md: no page but findings.md carries an ISO date, and every link into
findings.md names a heading that exists there.
"""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"
FINDINGS = DOCS / "findings.md"

DATE = re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b")
FINDINGS_LINK = re.compile(r"\(findings\.md#([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")
MD_LINK = re.compile(r"\[([^\]]*)\]\([^)]*\)")


def _pages() -> list[Path]:
    pages = sorted(DOCS.glob("*.md"))
    assert FINDINGS in pages, "docs/findings.md is missing"
    return pages


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lowercase, drop what is not a word character, a space or a
    hyphen (letters such as ε and τ are word characters and stay), spaces to hyphens."""
    text = MD_LINK.sub(r"\1", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor, outside code fences; a repeated slug gets GitHub's -1, -2, …"""
    seen: dict[str, int] = {}
    out: set[str] = set()
    fenced = False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def test_slug_follows_github():
    assert slug("TnT's voxel per τ") == "tnts-voxel-per-τ"
    assert slug("L_nocc and ε: what MS does with them") == "l_nocc-and-ε-what-ms-does-with-them"
    assert slug("The paper matrix: nine variants on four scenes") == (
        "the-paper-matrix-nine-variants-on-four-scenes"
    )
    assert slug("What made the hash grid's fast path fast") == (
        "what-made-the-hash-grids-fast-path-fast"
    )
    assert anchors("## A\n\n## A\n```\n## B\n```\n") == {"a", "a-1"}


def test_only_findings_carries_dates():
    offending = []
    for page in _pages():
        if page == FINDINGS:
            continue
        for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            if DATE.search(line):
                offending.append(f"docs/{page.name}:{number}: {line.strip()[:100]}")
    assert not offending, (
        "dated prose outside docs/findings.md (state what holds now and link to the findings "
        "section that has the dated figure):\n" + "\n".join(offending)
    )


def test_links_into_findings_name_its_headings():
    known = anchors(FINDINGS.read_text(encoding="utf-8"))
    broken = []
    for page in _pages():
        for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            for anchor in FINDINGS_LINK.findall(line):
                if anchor not in known:
                    broken.append(f"docs/{page.name}:{number}: findings.md#{anchor}")
    assert not broken, "links to no heading of docs/findings.md:\n" + "\n".join(broken)
