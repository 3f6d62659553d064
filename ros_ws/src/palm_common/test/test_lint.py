"""This package passes ruff with the repository's ruff.toml (docs/conventions.md, "Lint")."""

import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]


def _config() -> Path:
    """The repository's ruff.toml, found by walking up from this package."""
    for folder in PACKAGE.parents:
        if (folder / "ruff.toml").is_file():
            return folder / "ruff.toml"
    raise AssertionError(f"no ruff.toml in any folder above {PACKAGE}: the lint configuration")


def test_ruff_check():
    command = [sys.executable, "-m", "ruff", "check", "--no-cache", "--config", str(_config())]
    result = subprocess.run(command + [str(PACKAGE)], capture_output=True, text=True)
    assert result.returncode == 0, f"ruff check {PACKAGE}:\n{result.stdout}{result.stderr}"
