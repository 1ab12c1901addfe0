"""The documentation's own rules: pages say what is true now, with no commit hashes (history
is in git and, by version, in CHANGELOG.md), and the performance page stays short.

The pages checked are docs/*.md, README.md and CHANGELOG.md, and every file they bring
in: MkDocs snippets (``--8<-- "path"``, also ``path:start:end`` and the block form) and
the benchmark tables the site's hook reads from JSON (``<!-- bench-table -->``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md", ROOT / "CHANGELOG.md"]
PERFORMANCE_PAGE = ROOT / "docs" / "performance.md"
PERFORMANCE_LIMIT_BYTES = 15_000  # 15 KB: the current table, how to rerun it, what it means

# A commit hash: a word of 7-40 lowercase hex digits with at least one digit and one letter
# a-f. Words are runs of letters, digits and underscores, so seeds in file names
# (``seed1000001``) and numbers (``1000000``) are not hashes; a word after ``#`` is a
# colour code (``#ff0000``), not a hash.
# a content digest ("sha256:" and its hex, as score cards name a model) is not a commit
HASH = re.compile(r"(?<![#\w])(?<!sha256:)(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?!\w)")
# a snippet line: --8<-- "path" or --8<-- "path:start:end"; a bare --8<-- opens or closes a block
SNIPPET = re.compile(r'^\s*--8<--\s*(?:"([^"]*)"|\'([^\']*)\')?\s*$')
BENCH_TABLE = re.compile(r"<!-- bench-table(?::\s*(\S+))?\s*-->")
BENCH_JSON = Path("benchmarks") / "results" / "bench.json"


def _snippet_path(spec: str) -> Path:
    """The file of a snippet spec (``path``, ``path:start:end``), relative to the repository
    root (mkdocs.yml's snippets base path)."""
    return ROOT / spec.split(":", 1)[0].strip()


def included(page: Path) -> list[tuple[Path, str]]:
    """(file, its text) for the page and, recursively, every file it brings in."""
    out: list[tuple[Path, str]] = []
    todo, seen = [page], set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        text = path.read_text(encoding="utf-8")
        out.append((path, text))
        if path.suffix != ".md":
            continue
        in_block = False
        for line in text.splitlines():
            m = SNIPPET.match(line)
            if m:
                spec = m.group(1) or m.group(2)
                if spec is None:
                    in_block = not in_block
                elif spec.strip() and not spec.lstrip().startswith(";"):
                    todo.append(_snippet_path(spec))
            elif in_block and line.strip() and not line.strip().startswith(";"):
                todo.append(_snippet_path(line.strip()))
        for m in BENCH_TABLE.finditer(text):
            source = ROOT / (m.group(1) or BENCH_JSON)
            out.append((source, json.loads(source.read_text(encoding="utf-8"))["markdown"]))
    return out


def hashes(text: str) -> list[tuple[int, str]]:
    """(line number, word) for every commit-hash-like word of ``text``."""
    return [(n, m.group(0)) for n, line in enumerate(text.splitlines(), 1) for m in HASH.finditer(line)]


@pytest.mark.fast
def test_the_hash_pattern_finds_hashes_and_nothing_else():
    assert hashes("Commit 5b9ba21. Commit d9b19d33a40ebea282411c1f245d63f917e91e73+dirty.") == [
        (1, "5b9ba21"), (1, "d9b19d33a40ebea282411c1f245d63f917e91e73")]
    assert hashes("seed 1000001, seed1000001.mp4, 2000000 ns, #ff0000, facade, deadbeef, 1e-8, 0x80") == []
    assert hashes("(`a11c016`, a worktree)") == [(1, "a11c016")]
    assert hashes("model `sha256:ebeac3874f59`, commit ebeac3874f59") == [(1, "ebeac3874f59")]


@pytest.mark.fast
def test_the_pages_bring_in_their_snippets():
    files = {path for page in PAGES for path, _ in included(page)}
    assert ROOT / "CHANGELOG.md" in {p for p, _ in included(ROOT / "docs" / "changelog.md")}
    assert ROOT / "results" / "tables" / "tables.md" in files
    assert ROOT / BENCH_JSON in files


@pytest.mark.fast
@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_commit_hash_in_the_docs(page):
    found = [f"{path.relative_to(ROOT)}:{n}: {word}" for path, text in included(page) for n, word in hashes(text)]
    assert not found, "commit hashes (history goes to git and, briefly, to CHANGELOG.md):\n" + "\n".join(found)


@pytest.mark.fast
def test_the_performance_page_is_short():
    size = len(PERFORMANCE_PAGE.read_bytes())
    assert size <= PERFORMANCE_LIMIT_BYTES, (
        f"docs/performance.md is {size} bytes, over {PERFORMANCE_LIMIT_BYTES}: keep the current figures, their "
        "commands and dates; investigations go to git history")
