"""A ring's change between starved and fed located in time (``[numerics] switch_step_deg``; ringpack.packloop
.advance_located; docs/physics.md, "Where the long-run friction gap comes from").

Off by default in ``NumericsSpec`` (a model file without the key runs as before, bit for bit: the
oil-budget hashes in the convergence notes); the 4T50ME-X pack file sets 1/128° (issue 19 item 5). On: the oil budget closes to rounding at every step under the engine with the
parts that changed a ring's flag stepped again, those parts cost internal steps (the state's step count
grows), and the pack file carries the setting (degrees in the file, radians inside; a bad value is refused
with its key).
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from ringpack import load_model
from ringpack.errors import ModelFileError
from ringpack.model import NumericsSpec
from ringpack.model_io import model_from_toml_string

from engine_drive import drive

MODELS = Path(__file__).resolve().parents[2] / "models"
#: the 4T50ME-X pack file without its own ``switch_step_deg`` line (the tests below add theirs)
BASE = re.sub(r"(?m)^switch_step_deg = .*\n", "", (MODELS / "4t50mex_pack4.toml").read_text())


def _engine_run(switch_deg: float, revolutions: float = 2.0):
    """The pack under the engine at 75 % load (:func:`engine_drive.drive`); per communication step
    |budget_error| and the starved flags; the simulator at the end."""
    model = load_model(MODELS / "4t50mex_pack4.toml")
    model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics,
                                                                    switch_step=math.radians(switch_deg)))
    budget, flags = [], []

    def each(sim):
        out = sim.outputs()
        budget.append(abs(out.budget_error))
        flags.append(tuple(r.starved for r in out.rings))

    sim = drive(model, revolutions, each)
    return np.array(budget), flags, sim


def test_off_in_the_spec_and_on_in_the_4t50mex_pack():
    assert NumericsSpec().switch_step == 0.0
    assert model_from_toml_string(BASE, "x.toml", str(MODELS)).numerics.switch_step == 0.0
    assert load_model(MODELS / "4t50mex_pack4.toml").numerics.switch_step == pytest.approx(
        math.radians(1.0 / 128.0), rel=1e-15)


def test_the_pack_file_carries_the_setting_in_degrees():
    text = BASE.replace("[numerics]", "[numerics]\nswitch_step_deg = 0.0078125", 1)
    assert model_from_toml_string(text, "x.toml", str(MODELS)).numerics.switch_step == pytest.approx(
        math.radians(1.0 / 128.0), rel=1e-15)


@pytest.mark.parametrize("value, message", [("-0.01", "numerics.switch_step_deg = -0.01 is outside"),
                                            ("nan", "numerics.switch_step_deg = nan is outside"),
                                            ('"fine"', "numerics.switch_step_deg must be a number")])
def test_a_bad_setting_is_refused_with_its_key(value, message):
    text = BASE.replace("[numerics]", f"[numerics]\nswitch_step_deg = {value}", 1)
    with pytest.raises(ModelFileError, match=message.replace("(", r"\(")):
        model_from_toml_string(text, "x.toml", str(MODELS))


def test_the_budget_closes_at_every_step_with_the_changes_located():
    budget, flags, sim = _engine_run(1.0 / 128.0)
    assert budget.max() <= 1e-12, budget.max()
    # the rings do change between starved and fed (else nothing was located) ...
    changes = sum(a != b for a, b in zip(flags, flags[1:]))
    assert changes >= 10, changes
    # ... and the parts that changed them were stepped again: more internal steps than without
    _, _, plain = _engine_run(0.0)
    extra = sim.get_state().step - plain.get_state().step
    assert extra >= 3 * changes, (extra, changes)   # 324 for 43 changes (measured 2026-12-23)
    assert extra < 0.5 * plain.get_state().step
