"""Model files are untrusted input: bounded reads, profile files kept inside the model's folder, bounded fuzz.

A model file may come from someone else (with a scenario, in a bug report)
and an FMU reads one through its ``model_file`` parameter. Whatever it holds,
loading it ends with a model or a ``ModelFileError`` naming the file and the
problem -- never another exception, a hang on a device file, a read of a file
outside the model's directory it was not given, or a pack too large to hold.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from enginemodel import load_engine_params, load_lubricator_params
from ringpack import ModelFileError, load_model, model_from_toml_string
from ringpack.filelimits import MAX_MODEL_BYTES
from ringpack.model_io import MAX_LINER_CELLS, MAX_RINGS

MODELS = Path(__file__).resolve().parents[2] / "models"
RIG = MODELS / "floating_liner_rig.toml"          # the model with a profile_file


def _rig(tmp_path: Path, profile: str, name: str = "rig.toml") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    text = RIG.read_text(encoding="utf-8")
    path.write_text(text.replace('profile_file = "profiles/p1_top_ring.csv"', f"profile_file = {profile!r}"),
                    encoding="utf-8")
    return path


def _profile(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes((MODELS / "profiles" / "p1_top_ring.csv").read_bytes())
    return path


def test_profile_below_the_model_and_absolute_profiles_are_read(tmp_path):
    _profile(tmp_path / "models" / "profiles" / "p.csv")
    assert load_model(_rig(tmp_path / "models", "profiles/p.csv")).rings[0].profile.width > 0
    outside = _profile(tmp_path / "elsewhere" / "p.csv")
    assert load_model(_rig(tmp_path / "models", str(outside))).rings[0].profile.width > 0


@pytest.mark.parametrize("relative", ["../elsewhere/p.csv", "profiles/../../elsewhere/p.csv", "link/p.csv"])
def test_a_relative_profile_path_may_not_leave_the_models_directory(tmp_path, relative):
    _profile(tmp_path / "elsewhere" / "p.csv")
    (tmp_path / "models").mkdir()
    os.symlink(tmp_path / "elsewhere", tmp_path / "models" / "link")
    with pytest.raises(ModelFileError, match=r"ring\[1\]\.profile_file .* lies outside the model's directory"):
        load_model(_rig(tmp_path / "models", relative))


def test_device_files_are_not_read(tmp_path):
    with pytest.raises(ModelFileError, match="not a regular file"):
        load_model("/dev/zero")
    with pytest.raises(ModelFileError, match="profile_file.*not a regular file"):
        load_model(_rig(tmp_path, "/dev/zero"))
    with pytest.raises(ModelFileError, match="not a regular file"):
        load_engine_params("/dev/zero")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ModelFileError, match="not a regular file"):
        load_lubricator_params(fifo)      # refused at once, not blocked waiting for a writer


def test_files_over_the_size_limit_are_refused(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text(RIG.read_text(encoding="utf-8") + "#" * MAX_MODEL_BYTES, encoding="utf-8")
    for load in (load_model, load_engine_params):
        with pytest.raises(ModelFileError, match=f"limit of {MAX_MODEL_BYTES} bytes"):
            load(big)
    huge_profile = tmp_path / "huge.csv"
    with open(huge_profile, "w") as fh:
        fh.write("0 0\n" * (1 << 21))
    with pytest.raises(ModelFileError, match="profile_file.*limit of"):
        load_model(_rig(tmp_path, str(huge_profile)))


@pytest.mark.parametrize("text,words", [("a = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
                                        ("a = " + "{b = " * 3000 + "1" + "}" * 3000, "nested too deeply"),
                                        ("a = " + "9" * 5000, "4300 digits")])
def test_toml_the_parser_cannot_take_is_a_syntax_error(tmp_path, text, words):
    with pytest.raises(ModelFileError, match=f"not valid TOML: .*{words}"):
        model_from_toml_string(text, "deep.toml")
    path = tmp_path / "deep.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelFileError, match=words):
        load_engine_params(path)


def test_what_a_model_asks_for_is_bounded(tmp_path):
    text = (MODELS / "4t50mex_2ring.toml").read_text(encoding="utf-8")
    tiny = re.sub(r"cell_size_mm = [0-9.]+", "cell_size_mm = 0.005", text)
    with pytest.raises(ModelFileError, match=f"at most {MAX_LINER_CELLS}"):
        model_from_toml_string(tiny, "tiny_cells.toml")
    first = text.index("[[ring]]")
    second = text.index("[[ring]]", first + 1)
    after = text.index("\n[", second + 1) + 1          # the first table after the rings
    ring = text[first:second]
    rings = "".join(re.sub(r"offset_mm = [0-9.]+", f"offset_mm = {10 + 5 * k}", ring)
                    for k in range(MAX_RINGS + 1))
    many = text[:first] + rings + text[after:]
    with pytest.raises(ModelFileError, match=f"at most {MAX_RINGS} are allowed"):
        model_from_toml_string(many, "many_rings.toml")


def _mutate(text: str, rng: np.random.Generator) -> str:
    """One seeded edit of a model file: a character, a line, a value or a table."""
    lines = text.splitlines()
    if not lines:
        return "x = 1"
    kind = int(rng.integers(6))
    i = int(rng.integers(len(lines)))
    if kind == 0:
        pos = int(rng.integers(len(text)))
        return text[:pos] + chr(int(rng.choice([0, 10, 34, 39, 61, 91, 93, 123, 125, 35, 92, 0x2028]))) + text[pos + 1:]
    if kind == 1:
        del lines[i]
    elif kind == 2:
        lines.insert(i, lines[int(rng.integers(len(lines)))])
    elif kind == 3 and "=" in lines[i]:
        key = lines[i].split("=", 1)[0]
        value = rng.choice(["-1", "0", "1e308", "nan", "inf", '"x"', "true", "[]", "{}", "[1, 2]",
                            "1979-05-27", str(1 << 70), '"../../etc/passwd"', '"/dev/zero"'])
        lines[i] = f"{key}= {value}"
    elif kind == 4:
        lines.insert(i, rng.choice(["[geometry]", "[[ring]]", "[oil", "x = 1", "[ring]", "[[liner]]"]))
    else:
        lines = lines[:i]
    return "\n".join(lines)


@pytest.mark.parametrize("name,load", [
    ("4t50mex_2ring.toml", None), ("floating_liner_rig.toml", None),
    ("engine_4t50mex.toml", load_engine_params), ("lubricator_4t50mex.toml", load_lubricator_params),
])
def test_fuzzed_model_files_load_or_say_why(tmp_path, name, load):
    text = (MODELS / name).read_text(encoding="utf-8")
    rng = np.random.default_rng(sum(map(ord, name)))
    loaded = refused = 0
    path = tmp_path / name
    _profile(tmp_path / "profiles" / "p1_top_ring.csv")
    for _ in range(300):
        mutant = text
        for _ in range(int(rng.integers(1, 4))):
            mutant = _mutate(mutant, rng)
        try:
            if load is None:
                model_from_toml_string(mutant, str(path), tmp_path)
            else:
                path.write_text(mutant, encoding="utf-8")
                load(path)
            loaded += 1
        except ModelFileError as exc:
            assert str(exc).startswith(str(path)), exc
            refused += 1
    assert refused > 100 and loaded > 0, (loaded, refused)
