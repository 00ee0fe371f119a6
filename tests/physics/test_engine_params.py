"""Engine and lubricator model files: the published 4T50ME-X sets load, and bad files give
messages naming the file, the key and the allowed range."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from ringpack.errors import ModelFileError

from enginemodel import EngineParams, LubricatorParams, load_engine_params, load_lubricator_params

MODELS = Path(__file__).resolve().parents[2] / "models"


def test_engine_file_holds_the_4t50mex_set():
    params = load_engine_params(MODELS / "engine_4t50mex.toml")
    assert params == EngineParams()  # the built-in defaults are this file
    assert params.n_cylinders == 4 and params.bore == 0.5 and params.stroke == pytest.approx(2.2)
    assert params.omega_MCR == pytest.approx(123.0 * 2 * math.pi / 60)
    assert params.P_MCR == 6.0e6 and params.p_max_MCR == 18.0e6
    assert params.T_liner_top_MCR == pytest.approx(220.0 + 273.15)


def test_lubricator_file_holds_the_default_set():
    params = load_lubricator_params(MODELS / "lubricator_4t50mex.toml")
    assert params == LubricatorParams()
    assert params.cpi_cycles == (3, 2, 1) and params.injection_timing == pytest.approx(math.radians(310))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "model.toml"
    path.write_text(text)
    return path


def test_out_of_range_value_names_file_key_and_range(tmp_path):
    path = _write(tmp_path, "[geometry]\nbore_m = 3.0\n")
    with pytest.raises(ModelFileError) as err:
        load_engine_params(path)
    message = str(err.value)
    assert str(path) in message and "[geometry] bore_m = 3 m is outside" in message and "[0.05, 1.2] m" in message


def test_range_is_reported_in_file_units(tmp_path):
    with pytest.raises(ModelFileError, match=r"\[rating\] N_MCR_rpm = 5000 rpm is outside .*\[4\.77465, 3819\.72\] rpm"):
        load_engine_params(_write(tmp_path, "[rating]\nN_MCR_rpm = 5000\n"))
    with pytest.raises(ModelFileError, match=r"T_top_MCR_C = 600 C is outside .*\[-23\.15, 526\.85\] C"):
        load_engine_params(_write(tmp_path, "[liner]\nT_top_MCR_C = 600\n"))


def test_unknown_key_and_table_are_errors(tmp_path):
    with pytest.raises(ModelFileError, match=r"unknown key \[geometry\] bore_mm"):
        load_engine_params(_write(tmp_path, "[geometry]\nbore_mm = 500\n"))
    with pytest.raises(ModelFileError, match=r"unknown table \[turbo\]"):
        load_engine_params(_write(tmp_path, "[turbo]\nx = 1\n"))


def test_cross_checks_name_both_keys(tmp_path):
    with pytest.raises(ModelFileError, match=r"rod_length_m = 1 m must exceed \[geometry\] crank_radius_m = 1.1"):
        load_engine_params(_write(tmp_path, "[geometry]\nrod_length_m = 1.0\n"))
    with pytest.raises(ModelFileError, match="p_max_MCR_MPa = 10 MPa must exceed the compression pressure"):
        load_engine_params(_write(tmp_path, "[pressure]\np_max_MCR_MPa = 10.0\n"))
    with pytest.raises(ModelFileError, match="cycles_per_injection_load_max.*same length"):
        load_lubricator_params(_write(tmp_path, "[injection]\ncycles_per_injection = [2, 1]\n"))


def test_type_errors_and_missing_file(tmp_path):
    with pytest.raises(ModelFileError, match="n_cylinders must be an integer"):
        load_engine_params(_write(tmp_path, "[geometry]\nn_cylinders = 4.5\n"))
    with pytest.raises(ModelFileError, match="astern must be true or false"):
        load_engine_params(_write(tmp_path, "[speed]\nastern = 1\n"))
    with pytest.raises(ModelFileError, match="mode must be one of"):
        load_lubricator_params(_write(tmp_path, "[feed]\nmode = \"adaptive\"\n"))
    with pytest.raises(ModelFileError, match="not found"):
        load_engine_params(tmp_path / "nope.toml")


def test_flat_overrides_for_fmu_parameters():
    params = EngineParams().replace({"bore": 0.6, "n_cylinders": 6.0})
    assert params.bore == 0.6 and params.n_cylinders == 6 and isinstance(params.n_cylinders, int)
    lub = LubricatorParams().replace({"cpi_cycles[2]": 4, "cpi_load_max[1]": 0.3})
    assert lub.cpi_cycles == (3, 4, 1) and lub.cpi_load_max == (0.3, 0.7, 1.1)
    with pytest.raises(ModelFileError, match=r"EngineParams: bore = 2 m is outside the allowed range \[0.05, 1.2\] m"):
        EngineParams().replace({"bore": 2.0})
    with pytest.raises(ModelFileError, match="unknown parameter 'bore_m'"):
        EngineParams().replace({"bore_m": 0.5})
