"""A robust import: ``import rx200_opt`` loads no numba, OMPL or matplotlib, and works with no writable cache."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rx200_opt

PACKAGE = Path(rx200_opt.__file__).resolve().parent


def run(code: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=cwd, timeout=600, check=False
    )


def test_import_leaves_the_heavy_parts_for_first_use():
    """After import rx200_opt (and a Robot), numba, OMPL, matplotlib and scipy are not loaded."""
    out = run(
        "import sys, rx200_opt; rx200_opt.Robot(); "
        "print(sorted(m for m in ('numba', 'ompl', 'matplotlib', 'scipy') if m in sys.modules))"
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def read_only_copy(tmp_path: Path) -> tuple[Path, dict]:
    """The package copied where its __pycache__ cannot be written, and an environment with no user cache.

    Root ignores permission bits, so each cache directory is blocked by a *file* in its place too.
    """
    root = tmp_path / "site"
    shutil.copytree(PACKAGE, root / "rx200_opt", ignore=shutil.ignore_patterns("__pycache__"))
    for d in [root / "rx200_opt", *(p for p in (root / "rx200_opt").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a directory")
    blocked = tmp_path / "blocked"
    blocked.write_text("not a directory")
    for p in sorted(root.rglob("*"), reverse=True):
        p.chmod(0o555 if p.is_dir() else 0o444)
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(blocked / "numba"), HOME=str(blocked),
               XDG_CACHE_HOME=str(blocked / "cache"), PYTHONDONTWRITEBYTECODE="1")  # fmt: skip
    return root, env


CHECK = """
import warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    import tempfile
    {setup}
    import numpy as np
    import rx200_opt
    traj = rx200_opt.time_path(np.array([[0.0, 0, 0, 0, 0], [0.4, 0.2, -0.1, 0, 0.3], [0.8, 0, 0, 0, 0]]))
    traj2 = rx200_opt.time_path(np.array([[0.0, 0, 0, 0, 0], [0.4, 0.2, -0.1, 0, 0.3], [0.8, 0, 0, 0, 0]]))
assert traj.duration == traj2.duration > 0, traj.duration
ours = [str(w.message) for w in caught if "numba cache" in str(w.message)]
print(len(ours))
print(ours[0] if ours else "")
print(rx200_opt.__file__)
print(repr(traj.duration))
"""


def reference_duration() -> float:
    """The CHECK path's duration, timed here with the normally cached kernels."""
    W = np.array([[0.0, 0, 0, 0, 0], [0.4, 0.2, -0.1, 0, 0.3], [0.8, 0, 0, 0, 0]])
    return rx200_opt.time_path(W).duration


def test_import_and_timing_work_with_no_writable_cache(tmp_path):
    """No writable __pycache__ or user cache: the kernels cache under the temp directory, said once."""
    root, env = read_only_copy(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = run(CHECK.format(setup=f"tempfile.tempdir = {str(tmp)!r}"), env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    count, message, where, duration = out.stdout.strip().split("\n")
    assert where.startswith(str(root)) and count == "1" and float(duration) == reference_duration()
    assert str(tmp) in message and "cached in" in message
    assert any((tmp / f"rx200_opt-numba-{os.getuid()}").iterdir())


def test_import_and_timing_work_with_no_writable_directory_at_all(tmp_path):
    """Not even a temp directory: the kernels compile without a cache, said once, and time paths the same."""
    root, env = read_only_copy(tmp_path)
    out = run(CHECK.format(setup=f"tempfile.tempdir = {str(tmp_path / 'blocked' / 'tmp')!r}"), env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    count, message, where, duration = out.stdout.strip().split("\n")
    assert where.startswith(str(root)) and count == "1" and float(duration) == reference_duration()
    assert "without a cache" in message


def test_the_tests_run_on_the_installed_copy_when_ci_says_so():
    """With RX200_OPT_EXPECT_INSTALLED (CI's non-editable run), rx200_opt comes from site-packages, not the checkout."""
    if not os.environ.get("RX200_OPT_EXPECT_INSTALLED"):
        pytest.skip("only in CI's run against the non-editable install")
    checkout = Path(__file__).resolve().parent.parent
    # CI's virtual environment may live inside the checkout: what matters is that the package is the
    # installed copy under site-packages, not the checkout's own rx200_opt folder
    assert PACKAGE != checkout / "rx200_opt" and "site-packages" in PACKAGE.parts
    assert (PACKAGE / "urdf" / "rx200.urdf").is_file() and not (PACKAGE / "urdf").is_symlink()
