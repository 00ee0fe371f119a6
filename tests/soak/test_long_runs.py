"""Soak tests (``make soak``, not in the quick suite): a digital twin runs for hours, and a
physical input must never end a run (issue 8 §8). They run the default scenario through the
real FMUs (built once into a temporary folder) for 2,000 cycles at the shipped 0.125 deg internal
step (the changes between starved and fed located to 1/128 deg, as the pack file sets), and for 300
cycles at 0.5 deg, and require: completed (no step given up: every force
balance closed, if need be by the solver's or the master's retries), every cycle booked, the
oil budget closed, a positive film gap in every cycle."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "twin"))

from twinscenarios import write_scenario  # noqa: E402

pytestmark = pytest.mark.soak


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    from twin.build import build_fmus
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(out)
    return out


@pytest.mark.parametrize("cycles, step_deg", [(2000, 0.125), (300, 0.5)])
def test_default_scenario_runs_for_hours(tmp_path, fmu_dir, cycles, step_deg):
    from twin.runner import run_scenario
    from twin.scenario import load_scenario, with_overrides

    path = write_scenario(tmp_path, fmu_dir, name="soak", cycles=float(cycles), step_deg=1.0, change_at=4.0)
    scenario = with_overrides(load_scenario(path), parameters={"RingPack": {"max_step_angle": math.radians(step_deg)}})
    report = run_scenario(scenario, record=False)
    assert report.result.outcome.status == "completed"
    rows = [r for r in report.cycles if r["complete"]]
    assert len(rows) >= cycles - 1
    assert max(r["budget_error_max"] for r in rows) < 1e-9
    assert all(r["film_min"] > 0 for r in rows)
