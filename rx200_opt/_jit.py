"""Numba's options for the package's compiled kernels, decided once per process.

The kernels (:mod:`rx200_opt.timing.kernels`, :mod:`rx200_opt.collision.separation`) are compiled by
:func:`kernel`: no Python objects, numpy's error model (no exceptions on a division), the GIL
released, and ``cache=True`` where numba can cache (:func:`jit_options` finds out once and says a
fallback once).
"""

from __future__ import annotations

import functools
import os
import tempfile
import warnings
from collections.abc import Callable
from typing import Any

import numba

__all__ = ["jit_options", "kernel"]


def _cache_probe() -> None:  # pragma: no cover - never called: its source file is what numba locates
    pass


def _can_cache() -> bool:
    """Whether numba finds a writable cache for functions of this file (the check ``cache=True`` makes)."""
    try:
        numba.njit(cache=True)(_cache_probe)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return False
    return True


@functools.cache
def jit_options() -> dict:
    """Numba's caching for the kernels: ``cache=True`` wherever numba can cache.

    numba caches in the package's ``__pycache__``, or in its user cache (``NUMBA_CACHE_DIR`` or
    ``~/.cache/numba``); when none is writable (a read-only install on a locked-down machine)
    ``cache=True`` fails at import. Then the cache goes to ``rx200_opt-numba-<user id>`` under the temp
    directory (created private to the user, and used only if the user owns it); failing that, the
    kernels are compiled without a cache, in every process. Either fallback is said once, as a
    ``RuntimeWarning``.
    """
    if _can_cache():
        return {"cache": True}
    uid = os.getuid() if hasattr(os, "getuid") else 0
    previous = numba.config.CACHE_DIR  # type: ignore[attr-defined]  # numba.config sets its options at run time
    try:
        directory = os.path.join(tempfile.gettempdir(), f"rx200_opt-numba-{uid}")  # OSError: no temp dir
        os.makedirs(directory, mode=0o700, exist_ok=True)
        if hasattr(os, "getuid") and os.stat(directory).st_uid != uid:
            raise OSError(f"{directory} belongs to another user")
        numba.config.CACHE_DIR = directory  # type: ignore[attr-defined]  # (as above)
        if _can_cache():
            warnings.warn(
                f"rx200_opt: no writable numba cache next to the package or in the user's cache; the compiled "
                f"kernels are cached in {directory} (set NUMBA_CACHE_DIR to choose another place)",
                RuntimeWarning,
                stacklevel=2,
            )
            return {"cache": True}
    except OSError:
        pass
    numba.config.CACHE_DIR = previous  # type: ignore[attr-defined]  # (as above)
    warnings.warn(
        "rx200_opt: no writable numba cache directory (package, user cache, temp directory); the compiled kernels "
        "are compiled without a cache, once per process (set NUMBA_CACHE_DIR to a writable directory to keep them)",
        RuntimeWarning,
        stacklevel=2,
    )
    return {"cache": False}


def kernel(fn: Callable | None = None, *, refcounts: bool = True, **options: Any) -> Any:
    """Compile ``fn`` as one of the package's kernels; ``@kernel``, ``@kernel(inline="always")``, ...

    Args:
        fn: The function (None: return the decorator).
        refcounts: False compiles ``fn`` without numba's reference counting (its ``_nrt`` flag):
            every array argument of a call between compiled functions otherwise costs an atomic
            increment and decrement, which dominate a collision check's inner calls. Only for
            kernels that create no array (no ``np.empty``, no ``Generator.integers``, which
            allocates) and return none: numba refuses to compile those without it.
        **options: More of ``numba.njit``'s options.
    """
    if not refcounts:
        options["_nrt"] = False
    decorator = numba.njit(**jit_options(), error_model="numpy", nogil=True, **options)
    return decorator(fn) if fn is not None else decorator
