"""Finding node executables the way ``ros2 run PKG EXE`` does (SPEC §13)."""

from __future__ import annotations

import os

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


def executable_path(package: str, executable: str) -> str:
    """``<prefix>/lib/<package>/<executable>`` from the ament index; FileNotFoundError if it is not there."""
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, KeyError, ValueError, LookupError) as exc:
        raise FileNotFoundError(f"package '{package}' is not in the ament index "
                                f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}): {exc}") from None
    path = os.path.join(prefix, "lib", package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable '{executable}' in {os.path.dirname(path)}")
    return path
