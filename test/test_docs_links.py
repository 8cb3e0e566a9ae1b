"""The docs are a map that leads somewhere: README.md and docs/*.md link to files and sections that exist.

- Every relative link or image in README.md and docs/*.md names a file of the checkout, and its
  ``#anchor`` a heading of that file (GitHub's anchors: lower case, punctuation dropped, spaces to
  hyphens, ``-1``, ``-2``, … for a repeated heading).
- Every page in docs/ is linked from the README, and the README stays a map (≤ 250 lines).
- A section named in words — ``(docs/GUIDE.md, "Each estimator its own log")`` in a docstring,
  ``README "The main job"`` in a test — is a heading or a bold lead of that page, so a section moved
  or renamed fails here, not in a reader's hands.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 250

LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
BOLD_LEAD = re.compile(r"^\s*(?:[-*]\s+)?\*\*(.+?)\*\*")
# a page named, then a section in quotes: README, "The main job" / docs/GUIDE.md, "Sessions"
SECTION_REF = re.compile(r"\b(README|(?:docs/)?(?:GUIDE|CONTRACT|LIBRARY|RESULTS))(?:\.md)?,?\s+\"([^\"]+)\"")
SCANNED = ("src", "test", "benchmarks", "docs", "README.md")


def prose_lines(text):
    """The lines outside fenced code blocks, as (line number, line)."""
    fenced = False
    for number, line in enumerate(text.split("\n"), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            yield number, line


def slug(heading):
    """GitHub's anchor for a heading's text."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())     # a link: its words
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(text):
    seen, found = {}, set()
    for _, line in prose_lines(text):
        m = HEADING.match(line)
        if m:
            base = slug(m.group(2))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return found


def section_names(text):
    """Headings and bold leads (``**Under attack**``, ``- **A learner started again mid-session**``)."""
    names = []
    for _, line in prose_lines(text):
        m = HEADING.match(line) or BOLD_LEAD.match(line)
        if m:
            names.append(m.group(m.lastindex).strip().rstrip(".:").lower())
    return names


def broken_links(page, root=ROOT):
    """(line, target, why) for each relative link of ``page`` that leads nowhere."""
    broken = []
    for number, line in prose_lines(page.read_text("utf8")):
        for target in LINK.findall(re.sub(r"`[^`]*`", "", line)):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):          # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            if not file.is_relative_to(root):
                broken.append((number, target, "outside the checkout"))
            elif not file.exists():
                broken.append((number, target, "no such file"))
            elif anchor and file.suffix == ".md" and anchor not in anchors(file.read_text("utf8")):
                broken.append((number, target, f"no heading with anchor #{anchor} in {file.name}"))
    return broken


def page_of(name, root=ROOT):
    name = name.removeprefix("docs/")
    return root / "README.md" if name == "README" else root / "docs" / f"{name}.md"


def stale_section_refs(text, root=ROOT):
    """(line, page, section) for each section named in ``text`` that its page does not have."""
    stale = []
    for number, line in enumerate(text.split("\n"), 1):
        for name, section in SECTION_REF.findall(line):
            page = page_of(name, root)
            if not page.exists() or not any(section.lower() in s for s in section_names(page.read_text("utf8"))):
                stale.append((number, page.relative_to(root).as_posix(), section))
    return stale


def scanned_files():
    for top in SCANNED:
        path = ROOT / top
        files = [path] if path.is_file() else sorted(path.rglob("*"))
        for f in files:
            if f.suffix in (".py", ".md") and f.is_file() and "__pycache__" not in f.parts:
                yield f


# ---------------------------------------------------------------- the checker itself, on known cases

def test_anchors_are_githubs():
    assert slug("Fig. 4a — comparison at A5 (100 steps, 60 % optimal)") == "fig-4a--comparison-at-a5-100-steps-60--optimal"
    assert slug("A teacher who slips: ε estimated (issue 28, 21 Dec 2026)") == "a-teacher-who-slips-ε-estimated-issue-28-21-dec-2026"
    assert slug("The teaching page (teach_web)") == "the-teaching-page-teach_web"
    assert slug("`irldc/query` and A person's timing") == "irldcquery-and-a-persons-timing"
    assert anchors("# Speed\n```\n# not a heading\n```\n## Speed\n") == {"speed", "speed-1"}


def test_a_broken_link_or_anchor_is_found(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "GUIDE.md").write_text("# Title\n\n## Here it is\n")
    page = tmp_path / "README.md"
    page.write_text("[ok](docs/GUIDE.md#here-it-is) [gone](docs/B.md) [no anchor](docs/GUIDE.md#elsewhere)\n"
                    "`[in code](nowhere.md)` [web](https://example.org/x)\n```\n[fenced](nowhere.md)\n```\n")
    assert [t for _, t, _ in broken_links(page, tmp_path)] == ["docs/B.md", "docs/GUIDE.md#elsewhere"]


def test_a_section_named_that_is_not_there_is_found(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "GUIDE.md").write_text("# Title\n\n## Here it is\n")
    (tmp_path / "README.md").write_text("# Read me\n\n- **A bold lead.** and more\n")
    q = '"'          # so that the scan of this file does not take these for references
    text = (f"see (docs/GUIDE.md, {q}Here it is{q}) and README {q}a bold lead{q},\n"
            f"(GUIDE.md, {q}Gone away{q}), (README, {q}X{q})")
    assert stale_section_refs(text, tmp_path) == [(2, "docs/GUIDE.md", "Gone away"), (2, "README.md", "X")]


# ---------------------------------------------------------------- the checkout's docs

@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    broken = broken_links(page)
    assert not broken, "\n".join(f"{page.relative_to(ROOT)}:{n}: {t}: {why}" for n, t, why in broken)


def test_the_readme_is_a_map_to_every_page_of_docs():
    text = README.read_text("utf8")
    lines = text.count("\n")
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines: move detail into docs/ (at most {README_MAX_LINES})"
    linked = {(README.parent / t.partition("#")[0]).resolve() for t in LINK.findall(text)}
    unlinked = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not unlinked, f"README.md links to no {', '.join(unlinked)}"


def test_every_section_named_in_words_exists():
    stale = [f"{f.relative_to(ROOT)}:{n}: {page} has no section {section!r}"
             for f in scanned_files() for n, page, section in stale_section_refs(f.read_text("utf8"))]
    assert not stale, "\n".join(stale)
