"""Run every benchmark and print a Markdown report (paste it into docs/benchmarks.md).

Usage: ``make bench`` or ``python benchmarks/run.py [name ...]`` with names from BENCHMARKS.
"""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

BENCHMARKS = sorted(p.stem for p in HERE.glob("bench_*.py"))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    rev = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE
    ).stdout.strip()
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}, commit {rev or '?'}"


def main(names: list[str]) -> None:
    names = names or BENCHMARKS
    print(f"## Run of {datetime.date.today().isoformat()}")
    print()
    print(f"Machine: {machine()}")
    print()
    for name in names:
        mod = importlib.import_module(name)
        print("\n".join(mod.run()))
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
