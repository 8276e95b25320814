"""The workspace's config/ files (params, vehicle, scenarios, sets, campaigns) as a command finds them by default:
the working directory's (a checkout) or the copies installed with auv_bringup (setup.py: share/auv_bringup/config),
so that auv-launch, auv-report and `ros2 run` work from any directory."""

from __future__ import annotations

import sys
from pathlib import Path


def default_config(relative: str) -> Path:
    """config/<relative>: in the working directory (a checkout, whose edits win) or else as installed with this
    package (<prefix>/share/auv_bringup/config, through the ament index or this interpreter's prefix), so that
    auv-launch and `ros2 run` work from any directory; the checkout's path when neither is there (the one-line
    error then names it)."""
    local = Path("config") / relative
    if local.exists():
        return local
    shares = [Path(sys.prefix) / "share" / "auv_bringup"]
    try:
        from ament_index_python.packages import get_package_share_directory

        shares.insert(0, Path(get_package_share_directory("auv_bringup")))
    except (ImportError, LookupError, OSError, ValueError):
        pass  # no ament index here (AMENT_PREFIX_PATH unset, or not this package's prefix): the interpreter's
    return next((share / "config" / relative for share in shares if (share / "config" / relative).exists()), local)
