"""Results files name their commit, and ``bench stale`` finds those whose measured code changed since."""

from __future__ import annotations

import ast
import json
import os
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest

from rx200_opt.bench import provenance, stale
from rx200_opt.errors import BenchmarkError

GIT_ENV = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}


def git(repo: Path, *args: str) -> str:
    env = {**os.environ, **GIT_ENV}
    return subprocess.run(["git", *args], cwd=repo, env=env, check=True, capture_output=True, text=True).stdout.strip()


def commit_all(repo: Path, message: str) -> str:
    git(repo, "add", "-A")
    git(repo, "commit", "-q", "-m", message)
    return git(repo, "rev-parse", "HEAD")


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    """A checkout with a measured package, an unrelated module and a results folder."""
    git(tmp_path, "init", "-q")
    (tmp_path / "pkg" / "timing").mkdir(parents=True)
    (tmp_path / "pkg" / "timing" / "a.py").write_text("A = 1\n")
    (tmp_path / "pkg" / "other.py").write_text("B = 1\n")
    (tmp_path / "bench.py").write_text("print(1)\n")
    (tmp_path / "results").mkdir()
    commit_all(tmp_path, "code")
    return tmp_path


def stamp(repo: Path, name: str, measures: tuple[str, ...]) -> None:
    run = provenance.capture(measures, command="python bench.py --n 3", root=repo)
    (repo / "results" / name).write_text(provenance.header(run) + "# Figures\n\n| a | b |\n")


def by_name(repo: Path) -> dict[str, stale.Staleness]:
    return {Path(e.path).name: e for e in stale.check(repo / "results")}


def test_header_reads_back_what_capture_recorded(repo: Path) -> None:
    """The block a results file opens with gives back the commit, date, load, cores, command and paths."""
    run = provenance.capture(["bench.py", "pkg/timing/"], command="python bench.py --n 3", root=repo)
    text = provenance.header(run) + "# Title\n"
    back = provenance.parse(text)
    assert back is not None
    assert back.commit == git(repo, "rev-parse", "HEAD") and len(back.commit) == 40 and not back.dirty
    assert back.measures == ("bench.py", "pkg/timing") and back.command == "python bench.py --n 3"
    assert back.cores == os.cpu_count() and back.load_end is not None
    assert back.date == run.date and back.load == pytest.approx(run.load, abs=0.005)
    assert provenance.parse("# a table without a block\n") is None


def test_command_names_the_program_as_it_was_run() -> None:
    """A benchmark program reads as ``python PATH ...``, the console script as ``rx200-opt ...``."""
    assert provenance.command_line(["/usr/local/bin/rx200-opt", "bench", "sweep", "a b.toml"]) == (
        "rx200-opt bench sweep 'a b.toml'"
    )
    here = Path.cwd() / "benchmarks" / "fuzz.py"
    assert provenance.command_line([str(here), "--calls", "5"]) == "python benchmarks/fuzz.py --calls 5"


def test_dirty_tree_is_recorded(repo: Path) -> None:
    """A run on uncommitted edits to its measured code says so: the figures may come from code no commit holds."""
    (repo / "pkg" / "other.py").write_text("B = 2\n")
    assert not provenance.capture(["pkg/timing"], root=repo).dirty  # an edit outside the measured paths
    run = provenance.capture(["pkg"], root=repo)
    parsed = provenance.parse(provenance.header(run))
    assert run.dirty and parsed is not None and parsed.dirty


@pytest.mark.parametrize("bad", ["", "/abs/path", "../outside", "pkg/../../x"])
def test_measured_paths_must_be_repository_paths(repo: Path, bad: str) -> None:
    """A measured path that is not a path inside the repository is refused, naming it."""
    with pytest.raises(BenchmarkError, match="relative to the repository"):
        provenance.capture([bad], root=repo)


def test_every_benchmark_measures_paths_that_exist() -> None:
    """Each benchmark program's ``MEASURES`` names files or folders of this checkout."""
    root = Path(__file__).resolve().parents[1]
    declared = 0
    for program in sorted((root / "benchmarks").glob("*.py")):
        for node in ast.walk(ast.parse(program.read_text())):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "MEASURES" for t in node.targets):
                paths = ast.literal_eval(node.value)
                declared += 1
                assert [p for p in paths if not (root / p).exists()] == [], program.name
    assert declared >= 10


def test_broken_block_is_an_error_not_a_silent_pass(repo: Path) -> None:
    """A block with a field missing is reported, not read as current."""
    run = provenance.capture(["pkg"], root=repo)
    text = provenance.header(run).replace("- command:", "- comand:")
    with pytest.raises(BenchmarkError, match="lacks command"):
        provenance.parse(text)
    (repo / "results" / "broken.md").write_text(text)
    assert by_name(repo)["broken.md"].status == stale.UNREADABLE


def test_stale_lists_only_files_whose_measured_code_changed(repo: Path) -> None:
    """A change to a measured path after the named commit makes the file stale; other changes do not."""
    stamp(repo, "timing.md", ("bench.py", "pkg/timing"))
    stamp(repo, "other.md", ("pkg/other.py",))
    (repo / "results" / "legacy.md").write_text("# Written before the block existed\n")
    commit_all(repo, "results")
    first = by_name(repo)
    assert first["timing.md"].status == first["other.md"].status == stale.CURRENT
    assert first["legacy.md"].status == stale.NO_HEADER

    (repo / "pkg" / "timing" / "a.py").write_text("A = 2\n")
    commit_all(repo, "change the timing code")
    (repo / "pkg" / "timing" / "b.py").write_text("C = 1\n")  # uncommitted: staged, and counted
    git(repo, "add", "pkg/timing/b.py")
    after = by_name(repo)
    assert after["timing.md"].status == stale.STALE
    assert after["timing.md"].changed == ("pkg/timing/a.py", "pkg/timing/b.py") and after["timing.md"].commits == 1
    assert after["other.md"].status == stale.CURRENT

    text = stale.report(list(after.values()))
    assert "timing.md" in text and "other.md" not in text and "legacy.md" in text
    assert "other.md" in stale.report(list(after.values()), show_all=True)


def test_json_results_carry_the_same_provenance_and_go_stale_alike(repo: Path) -> None:
    """A JSON file's provenance object reads back; it is checked like a table, JSON without one is not listed."""
    run = provenance.capture(["pkg/timing"], command="python bench.py", root=repo)
    data = {provenance.KEY: provenance.as_dict(run), "records": [1, 2]}
    back = provenance.from_dict(json.loads(json.dumps(data))[provenance.KEY])
    assert replace(back, load_end=None) == run and back.load_end is not None
    (repo / "results" / "records.json").write_text(json.dumps(data))
    (repo / "results" / "raw.json").write_text(json.dumps([{"a": 1}]))
    commit_all(repo, "json results")
    assert by_name(repo)["records.json"].status == stale.CURRENT and "raw.json" not in by_name(repo)
    (repo / "pkg" / "timing" / "a.py").write_text("A = 4\n")
    commit_all(repo, "change")
    assert by_name(repo)["records.json"].status == stale.STALE
    del data[provenance.KEY]["measures"]
    (repo / "results" / "records.json").write_text(json.dumps(data))
    assert by_name(repo)["records.json"].status == stale.UNREADABLE


def test_unknown_commit_compares_from_the_files_own_commit(repo: Path) -> None:
    """A file naming a commit the repository lacks (a rebased branch) is compared from its own last commit."""
    run = replace(provenance.capture(["pkg/timing"], root=repo), commit="0123456789" * 4)
    (repo / "results" / "rebased.md").write_text(provenance.header(run))
    commit_all(repo, "results from a rebased branch")
    entry = by_name(repo)["rebased.md"]
    assert entry.status == stale.CURRENT and "not in this repository" in entry.note
    (repo / "pkg" / "timing" / "a.py").write_text("A = 3\n")
    commit_all(repo, "change")
    assert by_name(repo)["rebased.md"].status == stale.STALE


def test_bench_stale_command_reports_and_exits_0(repo: Path, capsys) -> None:
    """`rx200-opt bench stale` prints the stale files and exits 0 (a report, not a gate)."""
    from rx200_opt.cli import main

    stamp(repo, "timing.md", ("pkg/timing",))
    commit_all(repo, "results")
    (repo / "pkg" / "timing" / "a.py").write_text("A = 5\n")
    commit_all(repo, "change")
    assert main(["bench", "stale", "--results", str(repo / "results")]) == 0
    out = capsys.readouterr().out
    assert "results/timing.md" in out and "stale" in out and "pkg/timing/a.py" in out


def test_stale_needs_a_checkout(tmp_path: Path) -> None:
    """Outside a git checkout the command says what it needs instead of listing nothing."""
    (tmp_path / "results").mkdir()
    with pytest.raises(BenchmarkError, match="git checkout"):
        stale.check(tmp_path / "results", root=tmp_path)
