"""Finding node executables the way ``ros2 run PKG EXE`` does (docs/design.md §13), and the tools' own install prefix.

A sourced ROS 2 install sets AMENT_PREFIX_PATH; ``make setup`` installs into a venv and sets nothing. Every
entry point (the node executables' ``main``, auv-launch, auv-replay, auv-report) calls
:func:`ensure_own_prefix` first, so that the commands work with or without the variable and with or without
the venv activated: the prefix of the interpreter that runs the tool holds this project's ament index.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

VARIABLE = "AMENT_PREFIX_PATH"
MARKER_PACKAGE = "auv_common"  # every package of the project is installed together; one marker stands for all


def _has_marker(prefix: str | Path) -> bool:
    return (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / MARKER_PACKAGE).is_file()


def own_prefix() -> str | None:
    """The install prefix this code runs from, if it holds the project's ament index marker: the venv of the
    interpreter (sys.prefix; ``make setup``), else the prefix this module is installed under
    (<prefix>/lib/pythonX.Y/site-packages/auv_common/ament.py); None from a source tree without an install."""
    here = Path(__file__).resolve().parents
    candidates = [Path(sys.prefix)] + ([here[4]] if len(here) > 4 else [])
    return next((str(prefix) for prefix in candidates if _has_marker(prefix)), None)


def ensure_own_prefix(environ: dict | None = None) -> None:
    """Add the tool's own prefix to AMENT_PREFIX_PATH when the project's packages are not found without it.

    Unset or empty: it becomes the own prefix. Set, but to prefixes without this project (another ROS 2
    install sourced): the own prefix is appended, so that what the user sourced keeps precedence. Changes
    ``os.environ`` (the default), which the ament index reads on every lookup and child processes inherit.
    """
    environ = os.environ if environ is None else environ
    paths = [path for path in environ.get(VARIABLE, "").split(os.pathsep) if path]
    if any(_has_marker(path) for path in paths):
        return
    prefix = own_prefix()
    if prefix is not None:
        environ[VARIABLE] = os.pathsep.join(paths + [prefix])


def executable_path(package: str, executable: str) -> str:
    """``<prefix>/lib/<package>/<executable>`` from the ament index; FileNotFoundError if it is not there."""
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, KeyError, ValueError, LookupError, OSError) as exc:
        # OSError: the index raises it when AMENT_PREFIX_PATH is unset (and no own prefix was found)
        raise FileNotFoundError(f"package '{package}' is not in the ament index "
                                f"({VARIABLE}={os.environ.get(VARIABLE, '')!r}): {exc}") from None
    path = os.path.join(prefix, "lib", package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable '{executable}' in {os.path.dirname(path)}")
    return path
