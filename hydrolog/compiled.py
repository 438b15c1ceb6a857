"""Optional compilation of the scalar hot paths with numba (docs/kernel.md).

``jit(f)`` is ``numba.njit(cache=True)(f)`` when numba imports, else ``f`` itself: the same
source runs compiled or as plain Python, and tests/sim/test_fast.py checks that both give the
same numbers.  The compiled code is cached next to the source (or in numba's user cache when
that is read-only), so only the first run after an install pays the compile time.
"""

from __future__ import annotations

try:  # numba is a dependency (pyproject.toml); a broken or missing install falls back
    import numba as _numba
except Exception:  # noqa: BLE001 - any failure to import means: run plain Python
    _numba = None

HAVE_NUMBA = _numba is not None


def jit(f):
    """Compile ``f`` in nopython mode with an on-disk cache, or return it unchanged."""
    if _numba is None:
        return f
    return _numba.njit(cache=True)(f)


def jitable(f):
    """Let compiled code call ``f`` (numba's ``register_jitable``) while Python calls it as it is.

    For the elementwise laws that compiled functions call from inside (a plain function
    called from a :func:`jit` function must be one of these): ``f`` itself is returned, so its
    numpy form is untouched, and numba compiles it into each compiled caller.
    """
    if _numba is None:
        return f
    from numba.extending import register_jitable

    return register_jitable(f)
