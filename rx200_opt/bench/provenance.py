"""Provenance of a results file: the commit measured, the date, the machine's load, the command, the code.

Every table in ``benchmarks/results/`` begins with a block that :func:`header` writes and :func:`parse`
reads back, so a reader (and ``rx200-opt bench stale``) can tell which code produced the figures and on
how busy a machine. The block is markdown a reader sees, behind one HTML comment that marks it::

    <!-- provenance -->
    - commit: `0123abcd...` (tree clean)
    - date: 2026-12-23 23:40:12 UTC
    - load: 1.20 / 1.30 / 1.40 at the start, 1.80 / 1.40 / 1.40 at the end (1, 5, 15 min averages), 2 cores
    - command: `python benchmarks/timing.py --runs 5`
    - measures: `benchmarks/timing.py`, `rx200_opt/timing`, `rx200_opt/collision`

A JSON results file carries the same fields as its top-level ``"provenance"`` object (:func:`as_dict`,
:func:`from_dict`), beside its data.

*measures* are the git paths (files or folders, relative to the repository's root) whose code the figures
depend on: the benchmark program itself and the modules it times or checks. A benchmark declares them
(``MEASURES`` beside its ``main``); a change to any of them after the commit makes the file stale
(:mod:`rx200_opt.bench.stale`). A dirty tree (uncommitted edits to a measured path) means the figures
came from code no commit holds.

Usage from a benchmark program::

    from rx200_opt.bench.provenance import capture, header

    MEASURES = ("benchmarks/timing.py", "rx200_opt/timing", "rx200_opt/collision")
    run = capture(MEASURES)            # at the start: commit, date, load
    ...                                # the measurements
    text = header(run) + table        # at the end: adds the load then
"""

from __future__ import annotations

import datetime
import json
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from rx200_opt.errors import BenchmarkError

MARKER = "<!-- provenance -->"
"""The line that opens the provenance block of a results file."""

KEY = "provenance"
"""The key of a JSON results file's provenance object."""

Load = tuple[float, float, float]
"""The 1, 5 and 15 minute load averages (runnable processes, ``/proc/loadavg``)."""


@dataclass(frozen=True)
class Provenance:
    """Where the figures of one results file came from.

    Attributes:
        commit: the full hash of ``HEAD`` the program ran on (``"unknown"`` outside a git checkout).
        dirty: whether the measured paths had uncommitted changes (``git status``), so the figures
            may come from code no commit holds (other files, results tables among them, do not count).
        date: when the program started, UTC, ``YYYY-MM-DD HH:MM:SS``.
        load: load averages when it started.
        cores: processor cores of the machine (``os.cpu_count()``).
        command: the command line that wrote the file.
        measures: git paths (relative to the repository's root) whose code the figures depend on.
        load_end: load averages when the file was written, if recorded.
    """

    commit: str
    dirty: bool
    date: str
    load: Load
    cores: int
    command: str
    measures: tuple[str, ...]
    load_end: Load | None = None

    @property
    def short(self) -> str:
        """The commit's first 10 hex digits (``"unknown"`` stays so)."""
        return self.commit[:10]


def repository_root(start: Path | None = None) -> Path | None:
    """The root of the git work tree holding ``start``, or None outside one.

    Without ``start``: this package's checkout, else the working directory's (an installed copy lies
    outside any checkout).
    """
    starts = [Path(start)] if start is not None else [Path(__file__).resolve().parent, Path.cwd()]
    for where in starts:
        out = git_output(where.resolve(), "rev-parse", "--show-toplevel")
        if out:
            return Path(out)
    return None


def git_output(cwd: Path, *args: str) -> str | None:
    """``git args`` in ``cwd``: its stripped standard output, or None where git fails or is missing."""
    try:
        done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def load_average() -> Load:
    """The machine's 1, 5 and 15 minute load averages (``/proc/loadavg``; ``os.getloadavg`` elsewhere)."""
    try:
        fields = Path("/proc/loadavg").read_text().split()
        return float(fields[0]), float(fields[1]), float(fields[2])
    except (OSError, ValueError, IndexError):
        a, b, c = os.getloadavg()
        return a, b, c


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command that is running, as a shell would take it: ``python benchmarks/NAME.py ...``.

    The program's path is given relative to the working directory when it lies below it, so the line
    reads the same in every checkout; the project's console script reads ``rx200-opt ...``.
    """
    argv = list(sys.argv if argv is None else argv)
    if not argv or not argv[0] or argv[0] == "-c":
        return "python -c ..." if argv else "python"
    program = Path(argv[0])
    if program.name == "rx200-opt":
        return shlex.join(["rx200-opt", *argv[1:]])
    try:
        program = program.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        pass
    return shlex.join(["python", str(program), *argv[1:]])


def capture(measures: Sequence[str], command: str | None = None, root: Path | None = None) -> Provenance:
    """The provenance of a run starting now: commit, tree state, date, load, cores, command.

    Args:
        measures: git paths relative to the repository's root (files or folders) whose code the
            figures depend on; the benchmark program's own path belongs among them.
        command: the command line (default: this process's, by :func:`command_line`).
        root: a directory inside the git checkout (default: this package's).

    Returns:
        The run's :class:`Provenance`, without the load at the end (see :func:`header`).

    Raises:
        BenchmarkError: a path in ``measures`` that is empty, absolute or leaves the repository.
    """
    paths = tuple(_checked_path(p) for p in measures)
    where = repository_root(root)
    commit, dirty = "unknown", False
    if where is not None:
        commit = git_output(where, "rev-parse", "HEAD") or "unknown"
        status = git_output(where, "status", "--porcelain", "--untracked-files=no", "--", *paths)
        dirty = bool(status)
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S")
    return Provenance(commit, dirty, date, load_average(), os.cpu_count() or 1,
                      command if command is not None else command_line(), paths)  # fmt: skip


def _checked_path(path: str) -> str:
    text = str(path).strip().strip("/")
    if not text or Path(text).is_absolute() or str(path).startswith("/") or ".." in Path(text).parts:
        raise BenchmarkError(
            f"a measured path must be a git path relative to the repository's root (such as "
            f"'rx200_opt/timing'), got {path!r}"
        )
    return text


def _format_load(load: Load) -> str:
    return " / ".join(f"{x:.2f}" for x in load)


def header(run: Provenance, *, end: bool = True) -> str:
    """The provenance block that opens a results file (markdown, ending in a blank line).

    Args:
        run: from :func:`capture` at the start of the run.
        end: record the load averages now as the load at the end (the default; pass False to keep
            ``run.load_end`` as it is).

    Returns:
        The block: :data:`MARKER`, then one ``- key: value`` line each for the commit, the date, the
        load, the command and the measured paths.
    """
    if end:
        run = replace(run, load_end=load_average())
    tree = "tree dirty: uncommitted changes" if run.dirty else "tree clean"
    load = f"{_format_load(run.load)} at the start"
    if run.load_end is not None:
        load += f", {_format_load(run.load_end)} at the end"
    lines = [
        MARKER,
        f"- commit: `{run.commit}` ({tree})",
        f"- date: {run.date} UTC",
        f"- load: {load} (1, 5, 15 min averages), {run.cores} cores",
        f"- command: `{run.command}`",
        "- measures: " + ", ".join(f"`{p}`" for p in run.measures),
    ]
    return "\n".join(lines) + "\n\n"


_LINE = re.compile(r"^- (commit|date|load|command|measures): (.*)$")
_LOADS = re.compile(r"([0-9.]+) / ([0-9.]+) / ([0-9.]+) at the (start|end)")


def parse(text: str) -> Provenance | None:
    """The provenance block of a results file's text, or None where it has none.

    The block is looked for in the first 40 lines, as :func:`header` writes it.

    Raises:
        BenchmarkError: a block that is there but lacks a field or has one that does not read.
    """
    lines = text.splitlines()[:40]
    if MARKER not in lines:
        return None
    fields: dict[str, str] = {}
    for line in lines[lines.index(MARKER) + 1 :]:
        m = _LINE.match(line)
        if m is None:
            break
        fields[m.group(1)] = m.group(2)
    missing = [k for k in ("commit", "date", "load", "command", "measures") if k not in fields]
    if missing:
        raise BenchmarkError(f"the provenance block lacks {', '.join(missing)}; re-run the benchmark that wrote it")
    return _from_fields(fields)


def _from_fields(fields: dict[str, str]) -> Provenance:
    commit = re.match(r"^`([0-9a-f]+|unknown)` \(tree (clean|dirty)", fields["commit"])
    cores = re.search(r"(\d+) cores$", fields["load"])
    loads = {m.group(4): (float(m.group(1)), float(m.group(2)), float(m.group(3)))
             for m in _LOADS.finditer(fields["load"])}  # fmt: skip
    date = fields["date"].removesuffix(" UTC")
    if commit is None or cores is None or "start" not in loads or not re.fullmatch(r"[\d-]+ [\d:]+", date):
        raise BenchmarkError(
            f"the provenance block does not read: commit {fields['commit']!r}, date {fields['date']!r}, "
            f"load {fields['load']!r}; re-run the benchmark that wrote it"
        )
    measures = tuple(re.findall(r"`([^`]+)`", fields["measures"]))
    return Provenance(commit.group(1), commit.group(2) == "dirty", date, loads["start"], int(cores.group(1)),
                      fields["command"].strip().strip("`"), measures, loads.get("end"))  # fmt: skip


def as_dict(run: Provenance, *, end: bool = True) -> dict:
    """The provenance as a JSON results file's :data:`KEY` object (loads as lists, the dates as in the block).

    Args:
        run: from :func:`capture` at the start of the run.
        end: record the load averages now as the load at the end (as :func:`header` does).
    """
    if end:
        run = replace(run, load_end=load_average())
    return {"commit": run.commit, "dirty": run.dirty, "date": run.date, "load": list(run.load),
            "load_end": list(run.load_end) if run.load_end is not None else None, "cores": run.cores,
            "command": run.command, "measures": list(run.measures)}  # fmt: skip


def from_dict(data: object) -> Provenance:
    """The :class:`Provenance` of a JSON results file's :data:`KEY` object (as :func:`as_dict` writes it).

    Raises:
        BenchmarkError: an object that lacks a field or has one that does not read.
    """
    fields = ("commit", "dirty", "date", "load", "cores", "command", "measures")
    missing = [k for k in fields if not isinstance(data, dict) or k not in data]
    if missing or not isinstance(data, dict):
        raise BenchmarkError(f"the provenance object lacks {', '.join(missing)}; re-run the benchmark that wrote it")
    try:
        end = data.get("load_end")
        run = Provenance(str(data["commit"]), bool(data["dirty"]), str(data["date"]), _load_of(data["load"]),
                         int(data["cores"]), str(data["command"]), tuple(str(m) for m in data["measures"]),
                         None if end is None else _load_of(end))  # fmt: skip
    except (TypeError, ValueError) as exc:
        raise BenchmarkError(
            f"the provenance object does not read ({exc}); re-run the benchmark that wrote it"
        ) from exc
    return run


def _load_of(values: object) -> Load:
    """Three load averages from a JSON list (a TypeError or ValueError where it is none)."""
    if not isinstance(values, list | tuple) or len(values) != 3:
        raise ValueError(f"a load must be three numbers, got {values!r}")
    return float(values[0]), float(values[1]), float(values[2])


def read(path: str | os.PathLike[str]) -> Provenance | None:
    """The provenance of the results file at ``path``: a markdown block or a JSON file's :data:`KEY` object.

    A markdown file is read by :func:`parse`; a JSON file that is no object, or has no :data:`KEY`, has none.

    Raises:
        BenchmarkError: a block or object that does not read, or a JSON file that does not parse.
    """
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    if Path(path).suffix != ".json":
        return parse(text)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BenchmarkError(f"{path}: not JSON ({exc}); re-run the benchmark that wrote it") from exc
    return from_dict(data[KEY]) if isinstance(data, dict) and KEY in data else None
