"""Every code block of the README and of ``docs/*.md`` runs as written.

A reader copies a block and runs it; so does this test. Fenced blocks are read by their
language tag:

- ``python``: the page's Python blocks run in order in one fresh interpreter (later
  blocks use the names of earlier ones, as a reader pasting them would), in an empty
  working folder;
- ``bash``: each block runs with ``bash -e`` in the page's working folder, with the
  interpreter's ``bin/`` first on ``PATH`` (so ``cbkit`` is the installed command), and
  must exit 0;
- ``toml``: a robot file (it has ``[[joints]]``) loads with :func:`cbkit.load_robot`;
  any other TOML block parses;
- ``text``: output or a picture of a folder, not run. Every block has a tag: an untagged
  block fails (a command a reader would copy must say it is ``bash``).

A block that must not run here is preceded by ``<!-- not run: REASON -->`` (the README's
install commands, which are CI's own command): the test lists each with its reason, and
a marker without a reason fails.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

import cbkit

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"(?:<!--\s*not run:(?P<why>[^>]*)-->\s*\n)?^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```\s*$",
                   re.S | re.M)


@dataclass(frozen=True)
class Block:
    page: Path
    line: int
    lang: str
    body: str
    not_run: str | None   # the reason given, or None


def blocks(page: Path) -> list[Block]:
    text = page.read_text(encoding="utf-8")
    return [Block(page, text.count("\n", 0, m.start("body")) + 1, m["lang"], m["body"],
                  None if m["why"] is None else m["why"].strip()) for m in FENCE.finditer(text)]


ALL = [b for p in PAGES for b in blocks(p)]
RUN = [b for b in ALL if b.lang in ("python", "bash", "toml") and b.not_run is None]


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    env.pop("CBKIT_DEBUG", None)
    return env


def _where(b: Block) -> str:
    return f"{b.page.relative_to(ROOT)}:{b.line}"


def test_the_pages_have_blocks_to_run_and_every_skip_says_why():
    assert len(RUN) >= 10, [(_where(b), b.lang) for b in ALL]
    for b in ALL:
        assert b.not_run is None or b.not_run, f"{_where(b)}: '<!-- not run: -->' without a reason"
        assert b.lang in ("python", "bash", "toml", "text", "xml"), f"{_where(b)}: a block tagged {b.lang!r}"
    print(f"{len(RUN)} blocks run; not run: " + "; ".join(f"{_where(b)} ({b.not_run})" for b in ALL if b.not_run))


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if any(b.page == p and b.lang in ("python", "bash") for b in RUN)],
                         ids=lambda p: p.name)
def test_every_python_and_bash_block_of_a_page_runs(page, tmp_path):
    """The page's blocks, in page order (a bash block may write a file a later Python
    block reads, as a reader following the page would)."""
    for b in (b for b in RUN if b.page == page and b.lang in ("python", "bash")):
        if b.lang == "python":
            cmd = [sys.executable, "-c", b.body]
        else:
            cmd = ["bash", "-e", "-o", "pipefail", "-c", b.body]
        r = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{_where(b)} ({b.lang}) exited {r.returncode}:\n{b.body}\n--- stdout\n" \
                                  f"{r.stdout[-3000:]}\n--- stderr\n{r.stderr[-3000:]}"


@pytest.mark.parametrize("block", [b for b in RUN if b.lang == "toml"], ids=_where)
def test_every_toml_block_is_a_valid_file(block, tmp_path):
    data = tomllib.loads(block.body)
    if "joints" in data:
        path = tmp_path / "robot.toml"
        path.write_text(block.body, encoding="utf-8")
        robot = cbkit.load_robot(path)
        assert robot.dof == sum(2 if j["type"] == "S" else 0 if j["type"] == "F" else 1 for j in data["joints"])


def test_the_docs_have_an_index_of_every_page_linked_from_the_readme():
    """docs/index.md lists every page of docs/ once, on one line each with what it holds,
    every link resolves, and the README links the index."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    index = (root / "docs" / "index.md").read_text(encoding="utf-8")
    rows = [line for line in index.splitlines() if line.startswith("| [")]
    linked = [re.match(r"\| \[([\w.-]+)\]\(([\w.-]+)\) \| (.+) \|$", row) for row in rows]
    assert all(linked), rows
    assert all(m.group(1) == m.group(2) and len(m.group(3)) > 20 for m in linked)
    pages = sorted(p.name for p in (root / "docs").glob("*.md") if p.name != "index.md")
    assert sorted(m.group(2) for m in linked) == pages  # each page once, none missing, none extra
    assert "(docs/index.md)" in (root / "README.md").read_text(encoding="utf-8")
