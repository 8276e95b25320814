"""``njit``: numba's compiler where numba is installed, else the identity (the same source runs interpreted).

numba is a pinned dependency (requirements.txt); the fallback keeps the cores importable for analysis
on a machine without it.

numba imports ``coverage`` at its own import, when it is installed (mutmut and pytest-cov bring it), only to
report the lines it compiles to a coverage measurement running in the process. Where none runs -- ``coverage``
not imported yet, as in every node process -- that import is kept out: it was 0.1-0.2 s of CPU of the
0.5-0.7 s numba's import takes, in every process that imports numba (the simulator, the guidance, the launcher;
median of 8 side by side, 2026-12-25). The one thing lost: a coverage measurement started later in the same
process is not told the lines numba compiles (the kernels load from numba's cache, compiling nothing, and no tool
here measures coverage inside numba's kernels).
"""

from __future__ import annotations

import sys

try:
    if "coverage" in sys.modules:
        from numba import njit
    else:
        sys.modules["coverage"] = None  # type: ignore[assignment]  # `import coverage` raises ImportError
        try:
            from numba import njit
        finally:
            del sys.modules["coverage"]
except ImportError:  # pragma: no cover
    def njit(*_args, **_kwargs):  # type: ignore[no-redef]
        return lambda function: function

__all__ = ["njit"]
