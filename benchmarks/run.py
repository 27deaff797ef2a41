"""Run benchmarks, print their Markdown and write it to ``benchmarks/results/<name>.md``.

Usage: ``make bench`` or ``python benchmarks/run.py [name ...]`` with names from BENCHMARKS.

Each results file starts with one label line naming the machine and the date of the run, then the
benchmark's own Markdown. A benchmark with several tables also gets ``<name>.headline.md``: the
label and its headline section (the one whose heading starts with the module's ``HEADLINE``, by
default the first). docs/benchmarks.md shows the headline (or the whole file) verbatim between
``<!-- results: PATH -->`` and ``<!-- /results -->``; ``make docs`` copies them in.
"""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE))

BENCHMARKS = sorted(p.stem for p in HERE.glob("bench_*.py"))


def machine() -> str:
    """CPU, cores, Python, MuJoCo and kernel: what the timings depend on (no commit: git log has it)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import mujoco

        mj = f", MuJoCo {mujoco.__version__}"
    except ImportError:
        mj = ""
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}{mj}, {platform.system()} {platform.release()}"


def load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except OSError:
        return None


def label(start: datetime.datetime | None = None, load_start: float | None = None) -> str:
    """The first line of a results file: date, machine and the load the run met (a shared machine's
    load changes timings, not accuracies)."""
    start = start or datetime.datetime.now(datetime.UTC)
    loads = [x for x in (load_start, load_average()) if x is not None]
    load = f", load average {loads[0]:.1f}" + (f" to {loads[-1]:.1f}" if len(loads) > 1 else "") if loads else ""
    return f"Run of {start:%Y-%m-%d %H:%M} UTC on {machine()}{load}."


def sections(body: str) -> list[str]:
    """The body cut before each ``### `` heading (text before the first heading stays with it)."""
    parts, current = [], []
    for line in body.split("\n"):
        if line.startswith("### ") and any(x.strip() for x in current):
            parts.append("\n".join(current).strip("\n"))
            current = []
        current.append(line)
    parts.append("\n".join(current).strip("\n"))
    return parts


def headline(body: str, heading: str | None = None) -> str | None:
    """The headline section of a body with several, or None for a body of one section."""
    parts = sections(body)
    if len(parts) < 2:
        return None
    if heading is None:
        return parts[0]
    for part in parts:
        if part.startswith(f"### {heading}"):
            return part
    raise ValueError(f"no section starts with '### {heading}'")


def write(name: str, head: str, body: str, heading: str | None = None) -> str:
    """Write ``<name>.md`` (and ``<name>.headline.md`` for several sections); return the full text."""
    RESULTS.mkdir(exist_ok=True)
    text = f"{head}\n\n{body.strip()}\n"
    (RESULTS / f"{name}.md").write_text(text, encoding="utf-8")
    top = headline(body.strip(), heading)
    target = RESULTS / f"{name}.headline.md"
    if top is not None:
        target.write_text(f"{head}\n\n{top}\n", encoding="utf-8")
    elif target.exists():
        target.unlink()
    return text


def main(names: list[str]) -> None:
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        sys.exit(f"run.py: unknown benchmark {', '.join(unknown)} (known: {', '.join(BENCHMARKS)})")
    for name in names or BENCHMARKS:
        start, load_start = datetime.datetime.now(datetime.UTC), load_average()
        module = importlib.import_module(name)
        body = "\n".join(module.run())
        text = write(name, label(start, load_start), body, getattr(module, "HEADLINE", None))
        print(f"## {name}\n\n{text}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
