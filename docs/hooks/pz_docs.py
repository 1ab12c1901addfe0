"""MkDocs hooks for the pz-activetrack site (``hooks:`` in ``mkdocs.yml``).

* ``<!-- env-docstring -->`` in a page is replaced by the module docstring of
  ``pz_activetrack/envs/env.py``, read with :mod:`ast` (the package is not imported, so the
  site builds without SAPIEN or a Vulkan device), converted from reST inline markup to
  Markdown, with its headings moved to level 2.
* ``<!-- bench-table -->`` is replaced by the Markdown table that ``python -m
  benchmarks.bench`` recorded in ``benchmarks/results/bench.json``.
* ``<!-- setups-levels -->`` is replaced by the documentation of every setup beyond the
  paper's (task description, randomisations, success conditions) from
  :func:`pz_activetrack.envs.setups.describe`, with each one's pictures from
  ``docs/assets/levels`` (``python scripts/level_pictures.py``). This is the one part that
  imports the package: the setups are defined in code, in one place.
* Media files that live outside ``docs/`` (videos and plots under ``results/``,
  learning curves of the shipped trackers and targets) are added to the site under
  ``assets/``, so that pages link them with paths MkDocs checks in ``--strict`` builds.
* ``<video src="...">`` paths in pages are checked against the site's files and made
  relative to the page, since MkDocs does not rewrite raw HTML.
* The API reference renders the sources' reST-flavoured docstrings as Markdown; the
  leftovers of reST inline markup (``:class:`` before code, ``::`` ending a paragraph
  before an example) are removed from the HTML.
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

ENV_MARKER = "<!-- env-docstring -->"
# <!-- bench-table --> (benchmarks/results/bench.json) or <!-- bench-table: other.json -->
BENCH_PATTERN = r"<!-- bench-table(?::\s*(\S+))?\s*-->"
SETUPS_MARKER = "<!-- setups-levels -->"
ENV_MODULE = Path("pz_activetrack") / "envs" / "env.py"
BENCH_JSON = Path("benchmarks") / "results" / "bench.json"
ASSETS = "assets"
MEDIA_GLOBS = ("results/**/*.mp4", "results/**/*.png", "trackers/*/learning_curve.png", "targets/*/learning_curve.png")
DOCSTRING_TOP_LEVEL = 2


def _root(config) -> Path:
    return Path(config.config_file_path).resolve().parent


def module_docstring(path: Path) -> str:
    """The module docstring of ``path``, without importing it."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    if not doc:
        raise PluginError(f"{path} has no module docstring")
    return doc


def rest_to_markdown(text: str, top_level: int = DOCSTRING_TOP_LEVEL) -> str:
    """Inline reST (``code``, :role:`name`, ``::`` blocks) to Markdown; headings shifted to ``top_level``."""
    out: list[str] = []
    lines = text.splitlines()
    levels = [len(m.group(1)) for line in lines if (m := re.match(r"^(#+)\s", line))]
    shift = top_level - min(levels) if levels else 0
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.rstrip().endswith("::") and not line.strip().startswith(".."):
            # a literal block: the paragraph ends with "::", the block is indented below it
            out.append(_inline(line.rstrip()[:-1]))
            i += 1
            block: list[str] = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith((" ", "\t"))):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            indent = min(len(b) - len(b.lstrip()) for b in block if b.strip())
            out += ["", "```python", *(b[indent:] for b in block), "```", ""]
            continue
        heading = re.match(r"^(#+)(\s.*)$", line)
        if heading:
            out.append("#" * (len(heading.group(1)) + shift) + _inline(heading.group(2)))
        else:
            # reST continues a list item at its text's indentation (2 spaces after "* "),
            # Python-Markdown at 4: double the indentation so tables and paragraphs stay in the item
            indent = len(line) - len(line.lstrip(" "))
            out.append(" " * indent + _inline(line))
        i += 1
    return "\n".join(out)


def _inline(line: str) -> str:
    line = re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", line)  # :mod:`x`, :class:`~x.Y`
    return line.replace("``", "`")


def on_files(files, config):
    root = _root(config)
    for pattern in MEDIA_GLOBS:
        for path in sorted(root.glob(pattern)):
            uri = f"{ASSETS}/{path.relative_to(root).as_posix()}"
            if files.get_file_from_path(uri) is None:
                files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def on_page_markdown(markdown, page, config, files):
    root = _root(config)
    if ENV_MARKER in markdown:
        markdown = markdown.replace(ENV_MARKER, rest_to_markdown(module_docstring(root / ENV_MODULE)))
    if SETUPS_MARKER in markdown:
        markdown = markdown.replace(SETUPS_MARKER, setups_markdown())
    def bench_table(match: re.Match) -> str:
        path = Path(match.group(1)) if match.group(1) else BENCH_JSON
        try:
            return json.loads((root / path).read_text(encoding="utf-8"))["markdown"]
        except (OSError, KeyError, ValueError) as error:
            raise PluginError(f"{path}: no recorded benchmark table ({error})") from error

    return re.sub(BENCH_PATTERN, bench_table, markdown)


def setups_markdown() -> str:
    """Every setup beyond the paper's, documented, with its pictures."""
    # imported here: the rest of the site builds from files alone, and only this page needs the package
    from pz_activetrack.envs import setups

    parts = []
    for name in setups.SETUPS:
        if name in setups.PAPER_SETUPS:
            continue
        parts += [f"### {name}", "", setups.describe(name), "",
                  f"![{name}: the tracker's view](assets/levels/{name}_view.png){{ width=256 }} "
                  f"![{name}: from above](assets/levels/{name}_overview.png){{ width=360 }}", ""]
    return "\n".join(parts)


def on_page_content(html, page, config, files):
    def relative(match: re.Match) -> str:
        src = match.group(2)
        file = files.get_file_from_path(src)
        if file is None:
            raise PluginError(f"{page.file.src_uri}: video {src!r} is not a file of the site")
        return f"{match.group(1)}{file.url_relative_to(page.file)}{match.group(3)}"

    html = re.sub(r'(<(?:video|source)\b[^>]*\bsrc=")([^":]+)(")', relative, html)
    html = re.sub(r":(?:mod|class|func|meth|attr|data|exc|obj):(<code>)~?", r"\1", html)
    return re.sub(r"::(</p>)", r":\1", html)
