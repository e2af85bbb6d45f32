"""Which results files are stale: the code they measured changed after the commit they name.

A results file names its commit and the git paths it measures in its provenance block
(:mod:`rx200_opt.bench.provenance`). It is *stale* when ``git diff`` between that commit and the work
tree (later commits and uncommitted edits alike) touches any of those paths: its figures may no longer
be the code's. ``rx200-opt bench stale`` prints the list; it is a report for deciding what to re-run,
not a gate (the exit code is 0 whatever it finds).

A file measured on a commit this repository does not hold (a branch rebased before it landed, a
shallow clone) is compared from the last commit that changed the file itself, and says so: that
commit already held the figures, so the code at it is at least as new as the code measured. A file
without a provenance block is listed as such (written before the block existed; re-run it to stamp it).
A JSON results file is checked where it carries a provenance object (``"provenance"``, such as a sweep's
``records.json``); other JSON files hold data a markdown table beside them names.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rx200_opt.bench.provenance import Provenance, git_output, read, repository_root
from rx200_opt.errors import BenchmarkError, RX200Error

STALE = "stale"
CURRENT = "current"
NO_HEADER = "no provenance"
UNREADABLE = "unreadable provenance"


@dataclass(frozen=True)
class Staleness:
    """What became of the code one results file measured.

    Attributes:
        path: the results file, relative to the repository's root.
        status: :data:`STALE`, :data:`CURRENT`, :data:`NO_HEADER` or :data:`UNREADABLE`.
        provenance: the file's provenance block (None without a readable one).
        base: the commit compared from: the one named, or the file's own last commit where the named
            one is not in this repository ("" where there is none).
        changed: the measured files that differ between ``base`` and the work tree.
        commits: commits after ``base`` (on the way to ``HEAD``) that touch the measured paths.
        uncommitted: the measured files with uncommitted edits in the work tree.
        note: what the reader should know beside the status (a substitute base, a dirty tree, an error).
    """

    path: str
    status: str
    provenance: Provenance | None = None
    base: str = ""
    changed: tuple[str, ...] = ()
    commits: int = 0
    uncommitted: tuple[str, ...] = ()
    note: str = ""


def results_files(results: Path) -> list[Path]:
    """Every markdown table and JSON file under the results folder, sorted."""
    return sorted(p for pattern in ("*.md", "*.json") for p in results.rglob(pattern) if p.is_file())


def check_file(path: Path, root: Path) -> Staleness:
    """The staleness of one results file in the git checkout at ``root``."""
    rel = path.resolve().relative_to(root.resolve()).as_posix()
    try:
        prov = read(path)
    except RX200Error as exc:
        return Staleness(rel, UNREADABLE, note=str(exc))
    if prov is None:
        last = git_output(root, "log", "-1", "--format=%h %cs", "--", rel)
        if last is None or not last:
            return Staleness(rel, NO_HEADER, note="never committed")
        since = git_output(root, "rev-list", "--count", f"{last.split()[0]}..HEAD", "--", "rx200_opt")
        return Staleness(rel, NO_HEADER, note=f"file last committed {last}; {since} commits to rx200_opt/ since")
    notes = ["measured on a dirty tree"] if prov.dirty else []
    base = prov.commit
    if prov.commit == "unknown" or git_output(root, "cat-file", "-e", f"{prov.commit}^{{commit}}") is None:
        base = git_output(root, "log", "-1", "--format=%H", "--", rel) or ""
        notes.append(f"commit {prov.short} not in this repository; compared from the file's last commit "
                     f"{base[:10] or '(none)'}")  # fmt: skip
        if not base:
            return Staleness(rel, STALE, prov, note="; ".join(notes))
    diff = git_output(root, "diff", "--name-only", base, "--", *prov.measures)
    if diff is None:
        return Staleness(rel, STALE, prov, base, note="; ".join([*notes, "git diff failed"]))
    changed = tuple(line for line in diff.splitlines() if line)
    count = git_output(root, "rev-list", "--count", f"{base}..HEAD", "--", *prov.measures)
    commits = int(count) if count and count.isdigit() else 0
    edits = tuple((git_output(root, "diff", "--name-only", "HEAD", "--", *prov.measures) or "").splitlines())
    status = STALE if changed else CURRENT
    return Staleness(rel, status, prov, base, changed, commits, edits, "; ".join(notes))


def check(results: Path | None = None, root: Path | None = None) -> list[Staleness]:
    """The staleness of every results file.

    Args:
        results: the results folder (default: ``benchmarks/results`` of the checkout).
        root: a directory in the git checkout (default: the results folder's, else this package's).

    Raises:
        BenchmarkError: no git checkout, or no results folder.
    """
    where = repository_root(root if root is not None else results)
    if where is None:
        raise BenchmarkError(
            "`bench stale` compares commits, so it needs a git checkout; run it inside the repository "
            "(or pass --results DIR inside one)"
        )
    folder = Path(results) if results is not None else where / "benchmarks" / "results"
    if not folder.is_dir():
        raise BenchmarkError(f"no results folder at {folder}; pass --results DIR")
    entries = [check_file(p, where) for p in results_files(folder)]
    return [e for e in entries if not (e.path.endswith(".json") and e.status == NO_HEADER)]


def report(entries: Sequence[Staleness], *, show_all: bool = False, limit: int = 4) -> str:
    """A markdown table of the entries: every one with ``show_all``, else all but the current ones."""
    rows = [e for e in entries if show_all or e.status != CURRENT]
    counts = {s: sum(e.status == s for e in entries) for s in (STALE, CURRENT, NO_HEADER, UNREADABLE)}
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n) or "no results files"
    lines = [f"{len(entries)} results files: {summary}.", ""]
    if not rows:
        return "\n".join(lines)
    lines += ["| results file | measured at | status | changed since | note |", "|---|---|---|---|---|"]
    for e in rows:
        at = f"{e.provenance.short} ({e.provenance.date[:16]})" if e.provenance else "-"
        changed = ", ".join(e.changed[:limit])
        if len(e.changed) > limit:
            changed += f" and {len(e.changed) - limit} more"
        if e.changed:
            edits = f", {len(e.uncommitted)} with uncommitted edits" if e.uncommitted else ""
            changed = f"{len(e.changed)} files ({e.commits} commits{edits}): {changed}"
        lines.append(f"| {e.path} | {at} | {e.status} | {changed or '-'} | {e.note or '-'} |")
    return "\n".join(lines) + "\n"


def parser() -> argparse.ArgumentParser:
    """The parser of ``rx200-opt bench stale``."""
    p = argparse.ArgumentParser(
        prog="rx200-opt bench stale",
        description="List the results files under benchmarks/results/ whose measured code (the git paths their "
        "provenance block names) changed after the commit they name, and those without a provenance block. A "
        "report for deciding what to re-run, not a gate: the exit code is 0.",
    )
    p.add_argument("--results", type=Path, default=None, metavar="DIR",
                   help="the results folder (default: benchmarks/results of the checkout)")  # fmt: skip
    p.add_argument("--all", action="store_true", help="list the current files too")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``rx200-opt bench stale [--results DIR] [--all]``: print the report; 0 whatever it finds."""
    args = parser().parse_args(argv)
    print(report(check(args.results), show_all=args.all), end="")
    return 0
