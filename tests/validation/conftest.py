"""Fixtures of the validation tests: every study of models/studies/ run once on its --quick grid.

``quick_studies`` runs all studies with ``--quick`` (two local Dask workers)
into a session folder, once for all the study tests, and maps each study's
name to its summary (``report.values``: this project's value of every
published quantity). Set ``TWIN_STUDY_DIR`` to the folder of an earlier quick
run to reuse its points (a rerun only computes what is missing or changed).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def quick_studies(once) -> dict:
    from twin.study import run_studies
    from twin.studies.spec import study_names

    def run(out: Path) -> dict:
        summaries = run_studies(study_names(), quick=True, out=out, workers=2, progress=False)
        return {s["name"]: s for s in summaries}

    given = os.environ.get("TWIN_STUDY_DIR")
    return run(Path(given)) if given else once("studies", run)
