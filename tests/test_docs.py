"""The project documents itself: every citation of ``docs/`` resolves, and nothing cites a
document the repository does not ship.

* every ``docs/<page>.md`` or ``docs/<page>.md#<anchor>`` in the code, the README, the OpenAPI
  snapshot and the docs names an existing page and one of its headings (GitHub-style anchors);
* every relative link inside ``docs/`` resolves to a file (and heading) of the repository;
* no text cites the design notes the project was started from, by file name, by section number
  or by their old paths.
"""

from __future__ import annotations

import re
import unicodedata
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

# What is searched: the packages, tests, scripts and migrations, and the top-level texts.
TREES = ("server", "client", "tests", "scripts", "migrations", "docs", "docker", ".ci")
TOP_FILES = ("README.md", "openapi.yaml", "pyproject.toml")
SUFFIXES = {
    ".py",
    ".md",
    ".yaml",
    ".yml",
    ".toml",
    ".sh",
    ".txt",
    ".cfg",
    ".ini",
    ".js",
    ".html",
    ".css",
    "",
}
SKIP_PARTS = {"__pycache__", ".venv", "node_modules", ".mypy_cache", ".ruff_cache"}

# ``docs/<page>.md`` or ``docs/<page>.md#<anchor>``, not part of a longer path or URL.
DOC_REF = re.compile(r"(?<![\w./-])docs/([\w./-]+?\.md)(?:#([\w-]+))?")
# Markdown links: [text](target), excluding images' and absolute URLs' targets later.
MD_LINK = re.compile(r"\[[^\]\n]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")

# Citations of documents that do not ship with the project. Spelt in pieces so that this
# file does not match itself.
_D = "DES" + "IGN"
FORBIDDEN = [
    (re.compile(r"\b" + _D + r"\b"), f"the {_D} notes"),
    (re.compile(r"(?<![\w.])spec/"), "spec/"),
    (re.compile(r"shared/" + _D), f"shared/{_D}"),
]


def _texts() -> list[Path]:
    paths: list[Path] = [ROOT / name for name in TOP_FILES if (ROOT / name).is_file()]
    for tree in TREES:
        base = ROOT / tree
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*")):
            if not path.is_file() or SKIP_PARTS & set(path.relative_to(ROOT).parts):
                continue
            if path.suffix in SUFFIXES:
                paths.append(path)
    return paths


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError):
        return None


def slug(text: str) -> str:
    """GitHub's heading anchor: markup removed, lower case, punctuation dropped, spaces to
    hyphens (letters, digits, ``_`` and ``-`` kept)."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.replace("`", "").replace("*", "")
    text = text.strip().lower()
    out = []
    for ch in text:
        cat = unicodedata.category(ch)
        if ch in "-_ " or cat[0] in ("L", "N") or cat == "Mn":
            out.append("-" if ch == " " else ch)
    return "".join(out)


@cache
def anchors(page: Path) -> frozenset[str]:
    """Every heading anchor of a Markdown page, with GitHub's ``-1``, ``-2`` for repeats."""
    seen: dict[str, int] = {}
    found = set()
    in_fence = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        found.add(base if n == 0 else f"{base}-{n}")
    return frozenset(found)


def test_slug_follows_github() -> None:
    assert slug("Chen: beacon-linear") == "chen-beacon-linear"
    assert slug("Frames stored turned by 90 degrees") == "frames-stored-turned-by-90-degrees"
    assert slug("`auto` and `all`") == "auto-and-all"
    assert slug("RSS model fitting (log space)") == "rss-model-fitting-log-space"
    assert slug("Data-set format") == "data-set-format"


def test_docs_exist_with_an_index() -> None:
    for name in (
        "README.md",
        "architecture.md",
        "conventions.md",
        "api.md",
        "algorithms.md",
        "simulator.md",
        "datasets.md",
    ):
        assert (DOCS / name).is_file(), name
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    for page in sorted(DOCS.glob("*.md")):
        if page.name != "README.md":
            assert f"({page.name})" in index, f"docs/README.md does not link {page.name}"


def _doc_references() -> list[tuple[str, int, str, str | None]]:
    refs = []
    for path in _texts():
        text = _read(path)
        if text is None:
            continue
        rel = path.relative_to(ROOT).as_posix()
        for lineno, line in enumerate(text.splitlines(), 1):
            for m in DOC_REF.finditer(line):
                refs.append((rel, lineno, m.group(1), m.group(2)))
    return refs


def test_the_code_cites_the_docs() -> None:
    # The citations were repointed here; a tree with none left would make the next test vacuous.
    cited = {page for _, _, page, _ in _doc_references()}
    assert {"algorithms.md", "conventions.md", "api.md"} <= cited, cited


def test_every_docs_reference_resolves() -> None:
    broken = []
    for rel, lineno, page, anchor in _doc_references():
        target = DOCS / page
        if not target.is_file():
            broken.append(f"{rel}:{lineno}: docs/{page} does not exist")
        elif anchor is not None and anchor not in anchors(target):
            broken.append(f"{rel}:{lineno}: docs/{page}#{anchor}: no such heading")
    assert not broken, "\n".join(broken)


def test_relative_links_inside_docs_resolve() -> None:
    broken = []
    for page in sorted(DOCS.rglob("*.md")):
        in_fence = False
        for lineno, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            if FENCE.match(line):
                in_fence = not in_fence
                continue
            if in_fence:
                continue
            line = re.sub(r"`[^`]*`", "", line)  # code spans are not links
            for m in MD_LINK.finditer(line):
                target = m.group(1)
                if re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.I):  # http:, mailto:
                    continue
                path_part, _, anchor = target.partition("#")
                dest = page if not path_part else (page.parent / path_part).resolve()
                where = f"{page.relative_to(ROOT)}:{lineno}: {target}"
                if not dest.exists():
                    broken.append(f"{where}: no such file")
                elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                    broken.append(f"{where}: no such heading")
    assert not broken, "\n".join(broken)


@pytest.mark.parametrize(("pattern", "what"), FORBIDDEN, ids=[w for _, w in FORBIDDEN])
def test_nothing_cites_documents_that_do_not_ship(pattern: re.Pattern[str], what: str) -> None:
    me = Path(__file__).resolve()
    hits = []
    for path in _texts():
        if path.resolve() == me:
            continue
        text = _read(path)
        if text is None:
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{lineno}: {line.strip()}")
    assert not hits, f"citations of {what}, which the repository does not hold:\n" + "\n".join(hits)
