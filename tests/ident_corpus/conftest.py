"""Session fixtures of the corpus test: the cached corpus and the fits of every case."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from . import generate, score


@pytest.fixture(scope="session")
def corpus_dir() -> Path:
    """``.cache/ident_corpus/<source hash>/``, generated (2 workers) on first use."""
    return generate.ensure_corpus(workers=2)


@pytest.fixture(scope="session")
def truths(corpus_dir: Path) -> dict[str, dict]:
    return score.load_truths(corpus_dir)


@pytest.fixture(scope="session")
def fits(corpus_dir: Path) -> dict[str, dict]:
    """``ident.fit`` of every recording with default options (2 worker processes); the
    results are also written to ``.cache/ident_corpus/last_fits.json``."""
    res = score.fit_all(corpus_dir, workers=2)
    out = corpus_dir.parent / "last_fits.json"
    out.write_text(json.dumps(res, indent=1, default=str))
    return res
