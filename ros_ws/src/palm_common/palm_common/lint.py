"""Linting a folder with the repository's ruff configuration (docs/conventions.md, "Lint"): every
package's test/test_lint.py checks its own folder with it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def assert_clean(folder: Path) -> None:
    """Fails with ruff's findings unless `folder` passes `ruff check` with the ruff.toml found by
    walking up from it (the repository's)."""
    folder = folder.resolve()
    config = next((f / "ruff.toml" for f in folder.parents if (f / "ruff.toml").is_file()), None)
    assert config is not None, f"no ruff.toml in any folder above {folder}: the lint configuration"
    command = [sys.executable, "-m", "ruff", "check", "--no-cache", "--config", str(config)]
    result = subprocess.run([*command, str(folder)], capture_output=True, text=True)
    assert result.returncode == 0, f"ruff check {folder}:\n{result.stdout}{result.stderr}"
