"""tests/, benchmarks/ and experiments/ pass ruff with the repository's ruff.toml
(docs/conventions.md, "Lint"); each package's own test/test_lint.py lints its folder."""

from pathlib import Path

import pytest

from palm_common.lint import assert_clean

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("folder", ["tests", "benchmarks", "experiments"])
def test_ruff_check(folder):
    assert_clean(ROOT / folder)
