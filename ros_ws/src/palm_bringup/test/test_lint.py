"""This package passes ruff with the repository's ruff.toml (docs/conventions.md, "Lint")."""

from pathlib import Path

from palm_common.lint import assert_clean


def test_ruff_check():
    assert_clean(Path(__file__).resolve().parents[1])
