"""The master's retry of a discarded step: once, as two half steps, the crank angle input of
the second half advanced by the clock's rule, both logged; a second failure is reported with
the first one's message (the run then ends as any FMU error does)."""
from __future__ import annotations

import pytest

from twinfakes import fake_descriptions
from twinscenarios import write_scenario
from twin.errors import FMUError
from twin.scenario import load_scenario
from twin.stage import Stage
from twin.system import resolve


class FakeInstance:
    """Records do_step and write calls; discards the steps ``discard(t, h)`` says."""

    def __init__(self, name, discard):
        self.name, self.discard = name, discard
        self.steps, self.writes, self.messages = [], [], []

    def do_step(self, t, h):
        self.steps.append((t, h))
        if self.discard(t, h):
            raise FMUError(self.name, "fmi2DoStep", "discard", t, ("ring force balance did not converge",))

    def write(self, plan, row):
        self.writes.append(list(row))

    def log_note(self, level, text):
        self.messages.append((0.0, level, text))


def _stage(tmp_path, discard):
    path = write_scenario(tmp_path, tmp_path, name="retry")
    system = resolve(load_scenario(path), fake_descriptions(tmp_path, rings=2, liner=3))
    stage = Stage(system, ["RingPack"], {1: set()})
    stage.fmus = {"RingPack": FakeInstance("RingPack", discard)}
    stage._build_plans()
    return stage


def _values(stage, theta, omega):
    keys = [k for k, _ in stage._inputs["RingPack"][1]]
    values = {k: 1.0 for k in keys}
    values["load"] = 0.5
    values[str(stage.system.scenario.run.crank_angle)] = theta
    values[str(stage.system.scenario.run.crank_speed)] = omega
    return keys, values


def test_a_discarded_step_is_retried_as_two_half_steps(tmp_path):
    h = 1e-3
    stage = _stage(tmp_path, discard=lambda t, dt: dt == h)   # the full step fails, halves pass
    keys, values = _values(stage, 2.0, 10.0)
    stage.step(0, 0.5, h, dict(values), dict(values))
    fake = stage.fmus["RingPack"]
    assert fake.steps == [(0.5, h), (0.5, h / 2), (0.5 + h / 2, h / 2)]
    angle = keys.index(str(stage.system.scenario.run.crank_angle))
    assert fake.writes[-1][angle] == pytest.approx(2.0 + 10.0 * h / 2, rel=1e-15)   # second half's start
    assert fake.writes[-1][:angle] == fake.writes[0][:angle]                        # the rest held
    assert stage.retries == 1
    notes = [text for _, _, text in fake.messages]
    assert "retrying it as two half steps" in notes[0] and "solved the step" in notes[1]


def test_a_second_failure_is_reported_with_the_first_message(tmp_path):
    stage = _stage(tmp_path, discard=lambda t, dt: True)
    _, values = _values(stage, 2.0, 10.0)
    with pytest.raises(FMUError) as info:
        stage.step(0, 0.5, 1e-3, dict(values), dict(values))
    err = info.value
    assert err.status == "discard" and err.time == 0.5
    assert "did not converge" in str(err) and "retry as two half steps failed too" in str(err)


def test_an_error_status_is_not_retried(tmp_path):
    stage = _stage(tmp_path, discard=lambda t, dt: False)
    fake = stage.fmus["RingPack"]

    def error(t, h):
        fake.steps.append((t, h))
        raise FMUError("RingPack", "fmi2DoStep", "error", t, ("bad parameter",))

    fake.do_step = error
    _, values = _values(stage, 2.0, 10.0)
    with pytest.raises(FMUError, match="error"):
        stage.step(0, 0.5, 1e-3, dict(values), dict(values))
    assert len(fake.steps) == 1
