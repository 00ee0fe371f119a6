"""The `twin` command line: every subcommand answers --help; usage errors are one line."""
from __future__ import annotations

import subprocess
import sys

import pytest

from twinscenarios import REPO
from twin.cli import build_parser, main

COMMANDS = ("build", "run", "replay", "check", "bench", "export", "sweep")


def test_every_subcommand_is_registered():
    choices = build_parser()._subparsers._group_actions[0].choices
    assert set(COMMANDS) <= set(choices)


@pytest.mark.parametrize("command", COMMANDS)
def test_help(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: twin {command}")


def test_python_m_twin_help():
    out = subprocess.run([sys.executable, "-m", "twin", "--help"], cwd=REPO, capture_output=True, text=True,
                         check=True).stdout
    for command in COMMANDS:
        assert command in out


def test_bad_scenario_is_one_line_and_status_1(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 'x'\n")
    assert main(["run", str(bad), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and "'fmu'" in err


def test_replay_of_a_missing_file(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "none.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_replay_writes_csv_and_a_foxglove_layout_next_to_the_recording(tmp_path, capsys):
    import json

    from twinrecords import record_synthetic as _record

    _, path, _, _, _ = _record(tmp_path, steps=400)
    assert main(["replay", str(path), "--csv", str(tmp_path / "csv"), "--foxglove-layout"]) == 0
    out = capsys.readouterr().out
    layout = tmp_path / "synthetic.foxglove-layout.json"
    assert f"Foxglove layout: {layout}" in out and "recorded    " in out
    assert {"configById", "layout"} <= set(json.loads(layout.read_text()))
    assert not (tmp_path / "csv" / "liner_grid.csv").exists()         # the grid is /liner/film's array again
    assert (tmp_path / "csv" / "liner_film.csv").read_text().splitlines()[0].startswith("time_s,y[1],y[2],y[3],h[1]")
