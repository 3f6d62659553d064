"""tests/, benchmarks/ and experiments/ pass ruff with the repository's ruff.toml
(docs/conventions.md, "Lint"); each package's own test/test_lint.py lints its folder."""

import subprocess
import sys
from pathlib import Path

FOLDERS = ("tests", "benchmarks", "experiments")


def _root() -> Path:
    """The repository root: the folder with ruff.toml, found by walking up from this file."""
    for folder in Path(__file__).resolve().parents:
        if (folder / "ruff.toml").is_file():
            return folder
    raise AssertionError(f"no ruff.toml in any folder above {Path(__file__).resolve().parent}")


def test_ruff_check():
    root = _root()
    command = [
        sys.executable,
        "-m",
        "ruff",
        "check",
        "--no-cache",
        "--config",
        str(root / "ruff.toml"),
    ]
    result = subprocess.run(
        command + [str(root / f) for f in FOLDERS], capture_output=True, text=True
    )
    assert result.returncode == 0, (
        f"ruff check {' '.join(FOLDERS)}:\n{result.stdout}{result.stderr}"
    )
