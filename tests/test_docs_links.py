"""Every relative link of the documentation points at something that exists.

For README.md and every ``.md`` under ``docs/``: each relative Markdown link or image (``[text](path)``,
``![alt](path)``, ``[ref]: path``) must name an existing file or folder, and a ``#anchor`` (on another
page or on the page itself) must be the slug of one of that page's headings, by GitHub's rule.
External links (``http(s)://``, ``mailto:``) are not fetched. Links inside code (fenced blocks and
inline code spans) are not links and are skipped.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md")])

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
LINK = re.compile(r"\]\(\s*(<[^>]*>|[^)\s]*)(?:\s+(?:\"[^\"]*\"|'[^']*'|\([^)]*\)))?\s*\)")
REFERENCE = re.compile(r"^ {0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)", re.M)
ATX = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)(?:\s+#+)?\s*$")
SETEXT = re.compile(r"^ {0,3}(=+|-+)\s*$")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.I)
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def prose_lines(text: str) -> list[str]:
    """The page's lines with fenced code blocks blanked (line numbers kept)."""
    lines, fence = [], None
    for line in text.splitlines():
        match = FENCE.match(line)
        if fence is None and match:
            fence = match.group(1)[0] * len(match.group(1))
            lines.append("")
        elif fence is not None:
            if line.strip().startswith(fence) and not line.strip().strip(fence[0]):
                fence = None
            lines.append("")
        else:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: inline markup dropped, lowercased, punctuation other than ``-``
    and ``_`` removed, spaces turned into hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images keep their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = re.sub(r"(\*+|(?<!\w)_+|_+(?!\w))", "", text)  # emphasis markers, not snake_case
    text = text.replace("`", "").strip().lower()
    return "".join(ch for ch in text if ch.isalnum() or ch in "-_ ").replace(" ", "-")


def is_block(line: str) -> bool:
    """Whether ``line`` belongs to a table, list or quote (a ``---`` under it is no setext heading)."""
    return line.lstrip().startswith(("|", "-", "*", "+", ">"))


def anchors(page: Path) -> set[str]:
    """The anchors GitHub gives ``page``'s headings (repeats numbered ``-1``, ``-2``, ...), and any
    explicit ``<a name=...>`` / ``<a id=...>``."""
    lines = prose_lines(page.read_text(encoding="utf-8"))
    headings = []
    for i, line in enumerate(lines):
        atx = ATX.match(line)
        above = lines[i - 1] if i > 0 else ""
        if atx:
            headings.append(atx.group(2))
        elif SETEXT.match(line) and above.strip() and not ATX.match(above) and not is_block(above):
            headings.append(above.strip())
    found: set[str] = set()
    seen: dict[str, int] = {}
    for heading in headings:
        base = slug(heading)
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    found.update(HTML_ANCHOR.findall("\n".join(lines)))
    return found


def links(page: Path) -> list[tuple[int, str]]:
    """(line number, target) of every link and image of ``page`` outside code."""
    lines = prose_lines(page.read_text(encoding="utf-8"))
    text = INLINE_CODE.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), "\n".join(lines))
    found = []
    for pattern in (LINK, REFERENCE):
        for match in pattern.finditer(text):
            target = match.group(1).strip("<>")
            found.append((text.count("\n", 0, match.start()) + 1, target))
    return sorted(found)


def broken_links(page: Path, root: Path = REPO) -> list[str]:
    """One line per relative link of ``page`` whose file, folder or anchor does not exist (paths
    shown relative to ``root``)."""
    page, root = page.resolve(), root.resolve()
    problems = []
    for line, target in links(page):
        if not target or SCHEME.match(target):
            continue  # external (http, https, mailto, ...): not fetched
        path_part, _, anchor = target.partition("#")
        path_part = unquote(path_part.split("?", 1)[0])
        dest = page if not path_part else (page.parent / path_part).resolve()
        where = f"{page.relative_to(root)}:{line}: {target}"
        if not dest.exists():
            problems.append(f"{where}: {path_part} does not exist")
        elif anchor and dest.is_file() and dest.suffix == ".md" and unquote(anchor) not in anchors(dest):
            problems.append(f"{where}: {dest.relative_to(root)} has no heading #{anchor}")
    return problems


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_point_at_existing_files_and_headings(page: Path) -> None:
    assert broken_links(page) == []


def test_the_readme_and_the_docs_pages_are_checked() -> None:
    names = {str(p.relative_to(REPO)) for p in PAGES}
    assert "README.md" in names and "docs/architecture.md" in names and "docs/synthetic.md" in names


def test_the_slug_rule_is_githubs() -> None:
    assert slug("Game play and physics (`physics.py`)") == "game-play-and-physics-physicspy"
    assert slug("Speed: the emulator stack, the transport, the GPU path") == (
        "speed-the-emulator-stack-the-transport-the-gpu-path"
    )
    assert slug("The `--backend ale`: **real** Atari ROMs") == "the---backend-ale-real-atari-roms"
    assert slug("snake_case and 100k") == "snake_case-and-100k"


def test_the_checker_finds_broken_links_and_anchors(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text("# Other page\n\n## A section\n\n## A section\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text(
        "# Top\n\n"
        "[ok](other.md) [ok anchor](other.md#a-section) [repeat](other.md#a-section-1)\n"
        "![missing image](images/none.png) [bad anchor](other.md#nowhere) [self](#top)\n"
        "[self bad](#bottom) [web](https://example.com/x.md) `[code](nowhere.md)`\n\n"
        "```\n[fenced](nowhere.md)\n```\n\n[ref]: gone.md\n",
        encoding="utf-8",
    )
    assert broken_links(page, tmp_path) == [
        "page.md:4: images/none.png: images/none.png does not exist",
        "page.md:4: other.md#nowhere: other.md has no heading #nowhere",
        "page.md:5: #bottom: page.md has no heading #bottom",
        "page.md:11: gone.md: gone.md does not exist",
    ]
