"""Where the third-party flight-test records are: ``../shared/flight-test`` beside the checkout
(``AOA_VS_FLIGHT_TEST_DIR`` overrides it, e.g. for a worktree elsewhere); tests that need them
are skipped, with the reason printed, where they are absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FLIGHT_TEST = Path(os.environ.get("AOA_VS_FLIGHT_TEST_DIR",
                                  REPO.parent / "shared" / "flight-test"))
ATTAS = FLIGHT_TEST / "attas"
CITATION = FLIGHT_TEST / "citation"


def needs(folder: Path, what: str):
    """A skip mark for tests that need ``folder``."""
    return pytest.mark.skipif(not folder.is_dir(), reason=f"{what} flight-test data not found "
                              f"at {folder} (see docs/flight-test.md)")
