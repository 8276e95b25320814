"""ruff over the packages, the tests, the benchmarks and the tools (ruff.toml): no finding. A pyflakes-level
mistake (an unused import, an undefined name), an import out of order or a line past 120 columns fails here,
inside make test, as ament_flake8 fails a ROS package's tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import REPO


def test_ruff_finds_nothing():
    ruff = Path(sys.prefix) / "bin" / "ruff"
    result = subprocess.run([str(ruff), "check", "--no-cache", "--output-format", "concise", "."], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-5000:] + result.stderr[-2000:]
