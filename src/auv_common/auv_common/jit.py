"""``njit``: numba's compiler where numba is installed, else the identity (the same source runs interpreted).

numba is a pinned dependency (requirements.txt); the fallback keeps the cores importable for analysis
on a machine without it.
"""

from __future__ import annotations

try:
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*_args, **_kwargs):  # type: ignore[no-redef]
        return lambda function: function

__all__ = ["njit"]
