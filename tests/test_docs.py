"""README and docs/ read as documentation for users: tables generated, links alive, no lab notebook.

* Every results block (``<!-- results: PATH -->`` ... ``<!-- /results -->``) equals its file, and the
  file exists (``make docs`` rewrites them; ``scripts/update_docs.py``).
* Every relative link and image resolves, anchors included.
* README.md ≤ 250 lines, docs/benchmarks.md ≤ 400 lines.
* No commit hashes, issue numbers, branch names or development history: a page says what the code
  does and what a command measures, and git keeps how it got there.
* The shell blocks of README.md and docs/mujoco.md marked ``<!-- tested -->`` run as written.

Each checker is also run on planted violations, so a checker that stopped finding anything fails.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_spec = importlib.util.spec_from_file_location("update_docs", ROOT / "scripts" / "update_docs.py")
update_docs = importlib.util.module_from_spec(_spec)
sys.modules["update_docs"] = update_docs  # dataclasses look their module up there
_spec.loader.exec_module(update_docs)

PAGES = update_docs.pages(ROOT)
LIMITS = {"README.md": 250, "docs/benchmarks.md": 400}
# pages whose owners rewrite them in parallel work; their wording is checked once that lands
# (strict: a page that passes must leave this set)
PENDING: set[str] = set()

# 7-40 lower-case hex digits with at least one digit and one letter: an abbreviated or full git
# object name. Numbers (digits only) and words (letters only) are not; what looks like one but is
# not goes into ALLOWED_HEX.
HEX = re.compile(r"(?<![\w.-])(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])")
ALLOWED_HEX: set[str] = set()
ISSUE = re.compile(
    r"(?<![\w&])#\d+(?![\w-])|\bissues?[ -]#?\d+|\b(?:the|this|that|an?) issue'?s? (?:bar|goal|budget|option|policy|policies)\b"
    r"|\bissue'?s? (?:bar|goal|budget|option|policy|policies)\b",
    re.IGNORECASE,
)
BRANCH = re.compile(r"\b(?:on|from|of|in) (?:the )?branch\b|\bbranch [`'\"]?[\w.-]*\d|\bon main\b", re.IGNORECASE)
# phrases that narrate how the code came to be rather than what it does
HISTORY = re.compile(
    r"\b(?:previously|formerly|no longer(?! than)(?!$)|used to be|development note)\b"
    r"|\bmerged?\b"
    r"|\b(?:before|after|since|until) (?:the |this |that )?(?:merge|commit|rewrite|refactor|restructuring|change)\b"
    r"|\bearlier (?:run|runs|policy|policies|version|versions|build|builds|table|code)\b"
    r"|\b(?:the )?build before\b"
    r"|\b(?:was|were) (?:changed|renamed|moved|removed|replaced|dropped)\b"
    r"|\bnow (?:also|carries|carry|uses|use|defaults?|lists|writes|gives)\b"
    r"|\bfresh clone at\b",
    re.IGNORECASE,
)


def _git_branches() -> set[str]:
    """Local and remote branch names with a digit (names of plain words are caught by BRANCH's
    context instead, since words like ``main`` appear in prose)."""
    try:
        out = subprocess.run(["git", "for-each-ref", "--format=%(refname:lstrip=2)", "refs/heads", "refs/remotes"],
                             cwd=ROOT, capture_output=True, text=True, timeout=30).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return set()
    names = {line.split("/", 1)[-1] for line in out.splitlines() if line.strip()}
    return {n for n in names if re.search(r"\d", n) and n != "HEAD"}


def lint(text: str, branches: set[str] = frozenset()) -> list[str]:
    """Every hash, issue number, branch name and history phrase in ``text``, as 'line N: what: match'."""
    found = []
    for n, line in enumerate(text.split("\n"), 1):
        for m in HEX.finditer(line):
            if m[0] not in ALLOWED_HEX:
                found.append(f"line {n}: commit hash: {m[0]}")
        found += [f"line {n}: issue number: {m[0]}" for m in ISSUE.finditer(line)]
        found += [f"line {n}: branch: {m[0]}" for m in BRANCH.finditer(line)]
        for name in branches:
            if re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", line):
                found.append(f"line {n}: branch name: {name}")
        found += [f"line {n}: history: {m[0]}" for m in HISTORY.finditer(line)]
    return found


FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`|\*", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(text: str) -> set[str]:
    out, seen = set(), {}
    for m in re.finditer(r"^#{1,6} +(.+?) *#*$", FENCE.sub("", text), re.MULTILINE):
        s = slug(m[1])
        k = seen.get(s, 0)
        out.add(s if k == 0 else f"{s}-{k}")
        seen[s] = k + 1
    return out


def broken_links(page: Path) -> list[str]:
    """Relative links and images of ``page`` whose file, or whose #anchor in it, does not exist."""
    text = page.read_text(encoding="utf-8")
    prose = INLINE_CODE.sub("", FENCE.sub("", text))
    found = []
    for m in LINK.finditer(prose):
        target = m[1]
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            found.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest.read_text(encoding="utf-8")):
            found.append(f"{target}: no heading #{anchor} in {dest.name}")
    return found


def _rel(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def test_results_blocks_equal_their_files():
    problems = update_docs.differences(ROOT)
    assert not problems, "run `make docs` (python scripts/update_docs.py):\n" + "\n".join(problems)


def test_readme_shows_the_demo_table_and_benchmarks_their_results():
    readme = update_docs.blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert str(update_docs.DEMO_COPY) in [b.path for b in readme]
    # each benchmark's results on a page (docs/benchmarks.md, or the page of its topic), and
    # docs/benchmarks.md's index names every benchmark
    index = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    shown = {b.path for p in PAGES for b in update_docs.blocks(p.read_text(encoding="utf-8"))}
    for name in sorted(p.stem for p in (ROOT / "benchmarks").glob("bench_*.py")):
        assert f"`{name}`" in index, f"docs/benchmarks.md's index does not name {name}"
        if (ROOT / "benchmarks" / "results" / f"{name}.md").exists():
            assert {f"benchmarks/results/{name}.md", f"benchmarks/results/{name}.headline.md"} & shown, (
                f"no page shows {name}'s results"
            )


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page):
    assert not broken_links(page), f"{_rel(page)}: " + "; ".join(broken_links(page))


@pytest.mark.parametrize("name", sorted(LIMITS))
def test_page_length(name):
    n = len((ROOT / name).read_text(encoding="utf-8").splitlines())
    assert n <= LIMITS[name], f"{name} has {n} lines (at most {LIMITS[name]})"


@pytest.mark.parametrize(
    "page",
    [pytest.param(p, marks=pytest.mark.xfail(strict=True, reason="its owner's rewrite pending"))
     if _rel(p) in PENDING else p for p in PAGES],
    ids=_rel,
)  # fmt: skip
def test_no_hashes_issue_numbers_branches_or_history(page):
    found = lint(page.read_text(encoding="utf-8"), _git_branches())
    assert not found, f"{_rel(page)}:\n  " + "\n  ".join(found[:40])


def test_results_files_name_machine_and_date_and_no_hash():
    for path in sorted((ROOT / "benchmarks" / "results").glob("*.md")) + [ROOT / update_docs.DEMO_COPY]:
        first = path.read_text(encoding="utf-8").split("\n", 1)[0]
        assert re.match(r"^Run of \d{4}-\d{2}-\d{2}\b.* on \S", first), f"{path.name}: first line {first!r}"
        assert not lint(path.read_text(encoding="utf-8")), f"{path.name}: {lint(path.read_text(encoding='utf-8'))}"


# --- the checkers find what they are for -----------------------------------------------------


@pytest.mark.parametrize(
    "text, kind",
    [
        ("measured at commit 3f23111 on the idle machine", "commit hash"),
        ("the plugin of 339acfa", "commit hash"),
        ("see #15 for the budget", "issue number"),
        ("(#14)", "issue number"),
        ("the policies of issue 15", "issue number"),
        ("as issue-14 asked", "issue number"),
        ("it meets the issue's bar", "issue number"),
        ("a run of rl alone on branch issue-15-rl", "branch"),
        ("python benchmarks/run.py on main", "branch"),
        ("the policy is now also fine-tuned", "history"),
        ("after the merge the bank is faster", "history"),
        ("the earlier policy tracked worse", "history"),
        ("this no longer applies", "history"),
    ],
)
def test_lint_finds_planted_violations(text, kind):
    assert any(f": {kind}" in f for f in lint(f"A line.\n{text}\n")), lint(text)


@pytest.mark.parametrize(
    "text",
    [
        "force RMSE 1.02 × the noise; 0.0252 at 1e-12 and 2.5e-11, ratio 0.86 (0.85-0.86)",
        "σ = 1 on [0.1, 1.1) s at 140,786 steps/s and 1234567 samples",
        "the eccentric branch of the force-velocity relation; act[0], act[1]",
        "a [link](#rigid-tendons-at-the-hosts-step) and the thesis' Eq 7.18; decade 2026-12-24",
        "MODEL.md §5; σ rises 16-42 ms before the true onset",
        "1. [Local sensitivities](#1-local-sensitivities)",
    ],
)
def test_lint_passes_plain_documentation(text):
    assert lint(text) == []


def test_git_branch_names_are_found(monkeypatch):
    assert lint("the run of h30 gave 0.86", {"h30"}) == ["line 1: branch name: h30"]
    assert lint("a h300 bank", {"h30"}) == []


def test_blocks_checker_finds_a_stale_block_and_a_missing_file(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "t.md").write_text("label line\n\n| a |\n|---|\n| 1 |\n", encoding="utf-8")
    good = "# Page\n\n<!-- results: t.md -->\nlabel line\n\n| a |\n|---|\n| 1 |\n<!-- /results -->\n\ntext\n"
    (tmp_path / "README.md").write_text(good, encoding="utf-8")
    assert update_docs.differences(tmp_path) == []
    stale = good.replace("| 1 |\n<!--", "| 2 |\n<!--")
    (tmp_path / "README.md").write_text(stale, encoding="utf-8")
    (problem,) = update_docs.differences(tmp_path)
    assert "README.md:8: differs from t.md line 5" in problem and "| 2 |" in problem and "| 1 |" in problem
    assert update_docs.render(stale, tmp_path) == good
    (tmp_path / "docs" / "p.md").write_text("<!-- results: gone.md -->\nx\n<!-- /results -->\n", encoding="utf-8")
    assert any("gone.md does not exist" in p for p in update_docs.differences(tmp_path))
    with pytest.raises(update_docs.BlockError, match="has no"):
        update_docs.blocks("<!-- results: t.md -->\nx\n", "p.md")
    with pytest.raises(update_docs.BlockError, match="without an opening"):
        update_docs.blocks("x\n<!-- /results -->\n", "p.md")


def test_update_docs_check_exits_1_naming_the_file(tmp_path):
    shutil.copytree(ROOT / "scripts", tmp_path / "scripts")
    (tmp_path / "docs").mkdir()
    (tmp_path / "r.md").write_text("Run of 2026-01-01 on a machine.\n", encoding="utf-8")
    (tmp_path / "README.md").write_text("<!-- results: r.md -->\nold\n<!-- /results -->\n", encoding="utf-8")
    cmd = [sys.executable, str(tmp_path / "scripts" / "update_docs.py")]
    p = subprocess.run([*cmd, "--check"], capture_output=True, text=True)
    assert p.returncode == 1 and "r.md" in p.stderr and "old" in p.stderr
    assert subprocess.run(cmd, capture_output=True, text=True).returncode == 0
    assert subprocess.run([*cmd, "--check"], capture_output=True, text=True).returncode == 0
    assert "Run of 2026-01-01" in (tmp_path / "README.md").read_text(encoding="utf-8")


def test_link_checker_finds_missing_files_and_anchors(tmp_path):
    (tmp_path / "a.md").write_text(
        "# Title\n\n## Rigid tendons at the host's step\n## `bench_core`\n", encoding="utf-8"
    )
    page = tmp_path / "p.md"
    page.write_text(
        "[ok](a.md) [ok](a.md#rigid-tendons-at-the-hosts-step) [ok](a.md#bench_core) [ok](#here) [web](https://example.org/x)\n"
        "## Here\n[bad](b.md) ![bad](img/x.png) [bad](a.md#nowhere)\n```\n[code](not/a/link.md)\n```\n",
        encoding="utf-8",
    )
    assert broken_links(page) == [
        "b.md: no such file",
        "img/x.png: no such file",
        "a.md#nowhere: no heading #nowhere in a.md",
    ]


# --- the path for a MyoSuite user, as README.md and docs/mujoco.md write it ---------------------------------------------------


def marked_blocks(text: str) -> list[str]:
    """The ```sh blocks that follow a ``<!-- tested -->`` line."""
    return re.findall(r"^<!-- tested -->\n```sh\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def test_tested_blocks_are_found():
    assert marked_blocks("x\n<!-- tested -->\n```sh\necho hi\n```\n```sh\nnot this\n```\n") == ["echo hi\n"]


@pytest.mark.smoke
@pytest.mark.parametrize("name", ["README.md", "docs/mujoco.md"])
def test_marked_shell_blocks_run_as_written(name, tmp_path):
    """The MyoSuite path of README.md and docs/mujoco.md, verbatim, in an empty directory."""
    pytest.importorskip("myo_sim")
    scripts = marked_blocks((ROOT / name).read_text(encoding="utf-8"))
    assert scripts, f"{name} has no <!-- tested --> shell block"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    bindir = str(Path(sys.executable).parent)  # python and hillmj of this environment first on PATH
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    for script in scripts:
        p = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
        assert p.returncode == 0, f"{name} block failed:\n{script}\n--- stdout\n{p.stdout}\n--- stderr\n{p.stderr}"
