"""Copy every results table into the README and docs pages that show it (``make docs``).

A page shows a results file between two markers; the lines between them are the file, verbatim:

    <!-- results: benchmarks/results/bench_core.md -->
    ...the content of benchmarks/results/bench_core.md...
    <!-- /results -->

The path is relative to the repository root. The files are written by the commands that measure
them (``python benchmarks/run.py NAME`` writes ``benchmarks/results/NAME.md``), so a table on a
page is never typed by hand. Scripts that write into an output directory (``make demo`` writes
``out/demo/demo.md``, ``scripts/compare_myo.py`` ``myo_elbow_native.md``) have a committed copy in
docs/results/, which ``--from DIR`` refreshes from every file of that name in DIR.

    python scripts/update_docs.py [--from out/demo ...]   # rewrite every block from its file
    python scripts/update_docs.py --check                 # compare only; exit 1 naming the first difference
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OPEN = re.compile(r"^<!-- results: (?P<path>\S+) -->$")
CLOSE = "<!-- /results -->"
# committed copies of tables that scripts write into their output directories, under the same name
COPIES = Path("docs/results")
DEMO_COPY = COPIES / "demo.md"  # the demo's main table, shown in the README


@dataclass(frozen=True)
class Block:
    """One results block of a page: the file it shows, its lines now, and where it starts."""

    path: str
    lines: tuple[str, ...]
    line: int  # 1-based line number of the opening marker
    start: int  # index of the first content line
    stop: int  # index of the closing marker


class BlockError(ValueError):
    """A malformed block: an opening marker without its close, or a close without an opening."""


def pages(root: Path = ROOT) -> list[Path]:
    """README.md and every Markdown page under docs/ (the results copies under docs/results are data)."""
    docs = sorted(p for p in (root / "docs").rglob("*.md") if "results" not in p.relative_to(root / "docs").parts)
    return [root / "README.md", *docs]


def blocks(text: str, name: str = "page") -> list[Block]:
    """The results blocks of a page's text, in order."""
    lines = text.split("\n")
    out, i = [], 0
    while i < len(lines):
        if lines[i].strip() == CLOSE:
            raise BlockError(f"{name}:{i + 1}: '{CLOSE}' without an opening '<!-- results: PATH -->'")
        m = OPEN.match(lines[i].strip())
        if m:
            j = i + 1
            while j < len(lines) and lines[j].strip() != CLOSE:
                if OPEN.match(lines[j].strip()):
                    raise BlockError(f"{name}:{j + 1}: a results block opened inside the block of line {i + 1}")
                j += 1
            if j == len(lines):
                raise BlockError(f"{name}:{i + 1}: '<!-- results: {m['path']} -->' has no '{CLOSE}'")
            out.append(Block(m["path"], tuple(lines[i + 1 : j]), i + 1, i + 1, j))
            i = j
        i += 1
    return out


def file_lines(path: Path) -> tuple[str, ...]:
    """A results file as the lines a block holds (its final newline ends the last line)."""
    return tuple(path.read_text(encoding="utf-8").rstrip("\n").split("\n"))


def render(text: str, root: Path = ROOT, name: str = "page") -> str:
    """The page's text with every block's content replaced by its file."""
    lines = text.split("\n")
    for b in reversed(blocks(text, name)):
        lines[b.start : b.stop] = file_lines(root / b.path)
    return "\n".join(lines)


def differences(root: Path = ROOT, page_paths: list[Path] | None = None) -> list[str]:
    """One message per block that differs from its file or whose file is missing: page and line,
    the file, and the first differing line of each."""
    problems = []
    for page in page_paths or pages(root):
        rel = page.relative_to(root)
        for b in blocks(page.read_text(encoding="utf-8"), str(rel)):
            source = root / b.path
            if not source.is_file():
                problems.append(f"{rel}:{b.line}: the block's file {b.path} does not exist")
                continue
            want = file_lines(source)
            if b.lines == want:
                continue
            k = next((k for k, (x, y) in enumerate(zip(b.lines, want)) if x != y), min(len(b.lines), len(want)))
            have = b.lines[k] if k < len(b.lines) else "(end of block)"
            need = want[k] if k < len(want) else "(end of file)"
            problems.append(
                f"{rel}:{b.line + 1 + k}: differs from {b.path} line {k + 1}:\n  page: {have}\n  file: {need}"
            )
    return problems


def copy_from(directory: Path, root: Path = ROOT) -> list[Path]:
    """Refresh each committed copy in docs/results/ from the file of the same name in ``directory``."""
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory} is not a directory (run the command that writes it first)")
    copied = []
    for copy in sorted((root / COPIES).glob("*.md")):
        source = directory / copy.name
        if source.is_file():
            shutil.copyfile(source, copy)
            copied.append(copy)
    if not copied:
        raise FileNotFoundError(f"{directory} has none of the files of {COPIES}/")
    return copied


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare only; exit 1 if a block differs from its file")
    ap.add_argument(
        "--from",
        dest="sources",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="refresh docs/results/NAME.md from DIR/NAME.md (e.g. out/demo); repeatable",
    )
    args = ap.parse_args(argv)
    try:
        for directory in [] if args.check else args.sources:
            for copy in copy_from(directory):
                print(f"update_docs: {copy.relative_to(ROOT)} from {directory}")
        if args.check:
            problems = differences()
            for p in problems:
                print(f"update_docs: {p}", file=sys.stderr)
            return 1 if problems else 0
        missing = [f"{page.relative_to(ROOT)}:{b.line}: {b.path}" for page in pages()
                   for b in blocks(page.read_text(encoding="utf-8"), str(page)) if not (ROOT / b.path).is_file()]  # fmt: skip
        if missing:
            print("update_docs: missing results files (nothing written):\n  " + "\n  ".join(missing), file=sys.stderr)
            return 1
        for page in pages():
            text = page.read_text(encoding="utf-8")
            new = render(text, ROOT, str(page.relative_to(ROOT)))
            if new != text:
                page.write_text(new, encoding="utf-8")
                print(f"update_docs: rewrote {page.relative_to(ROOT)}")
    except (BlockError, FileNotFoundError) as exc:
        print(f"update_docs: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
