"""Sweeps: the grid, and a two-point sweep on a local Dask cluster with the real FMUs."""
from __future__ import annotations

import pytest

from twinscenarios import write_scenario
from twin.sweep import grid, heat_maps, parse_values, run_sweep, write_csv


def test_values_and_grid():
    assert parse_values("RingPack.ring[1].radius=0.1:0.3:3") == ("RingPack.ring[1].radius", [0.1, 0.2, 0.3])
    assert parse_values("RingPack.quill.position=0.05,0.2") == ("RingPack.quill.position", [0.05, 0.2])
    with pytest.raises(ValueError, match="start:stop:count"):
        parse_values("radius=1:2:3")
    points = grid([("A.a", [1.0, 2.0]), ("B.b", [10.0, 20.0, 30.0])])
    assert len(points) == 6 and points[0] == {"A.a": 1.0, "B.b": 10.0} and points[1] == {"A.a": 1.0, "B.b": 20.0}


def test_heat_map_and_csv_from_rows(tmp_path):
    params = [("RingPack.ring[1].radius", [0.1, 0.2]), ("RingPack.quill.position", [0.1, 0.2, 0.3])]
    rows = [dict(p, status="ok", consumption=i * 0.1) for i, p in enumerate(grid(params))]
    rows[-1] = dict(rows[-1], status="failed", message="boom")
    assert write_csv(rows, tmp_path / "s.csv").read_text().splitlines()[0].startswith("RingPack.ring[1].radius,")
    (png,) = heat_maps(rows, params, ["consumption"], tmp_path)
    assert png.name == "consumption.png" and png.stat().st_size > 5000


def test_two_point_sweep_on_a_local_cluster(tmp_path, fmu_dir):
    path = write_scenario(tmp_path, fmu_dir, name="sweep", cycles=1.0, step_deg=6.0, change_at=5.0)
    params = [("RingPack.quill.position", [0.1, 0.3])]
    rows = run_sweep(path, params, cycles=1.0, workers=2, progress=False)
    assert [r["status"] for r in rows] == ["ok", "ok"], [r.get("message") for r in rows]
    assert [r["RingPack.quill.position"] for r in rows] == [0.1, 0.3]
    assert all(r["E_fric"] > 0 for r in rows)


def test_swept_parameters_are_checked_and_typed_by_the_fmu(fmu_dir, tmp_path):
    from twin.sweep import check_params

    path = write_scenario(tmp_path, fmu_dir, name="sweep")
    params, units = check_params(path, [("RingPack.quill.position", [0.1, 0.3]), ("RingPack.nx", [60.0, 80.0])])
    assert params == [("RingPack.quill.position", [0.1, 0.3]), ("RingPack.nx", [60, 80])]
    assert isinstance(params[1][1][0], int) and units["RingPack.quill.position"] in ("1", "-")
    rows = [dict(p, status="ok", consumption=1.0) for p in grid(params)]
    (png,) = heat_maps(rows, params, ["consumption"], tmp_path, units)
    assert png.stat().st_size > 5000
    from twin.sweep import axis_label
    radius = check_params(path, [("RingPack.ring[1].radius", [0.1, 0.2])])[1]
    assert axis_label("RingPack.ring[1].radius", radius) == "RingPack.ring[1].radius [m]"
