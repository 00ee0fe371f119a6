"""Ring-pack model files (TOML) to :class:`~ringpack.model.PackModel` and back to a dict.

File layout (units in the key suffix; SI after loading)::

    name = "..."                     source = "thesis Table 5.1"
    [geometry]  bore_mm  crank_radius_mm  rod_length_mm
    [[ring]]    name  width_mm  radius_mm  xh0  shape ("circular"|"parabolic")
                | profile_file (x mm, height µm; below the model file's directory, or absolute)
                | profile_x_mm + profile_height_um (inline table)
                p_spring_kPa | tangential_force_N | radial_load_N
                offset_mm  pressure_drop (fraction, required except for the last ring)
                groove_clearance_mm (collapse limit, optional, default 0.2 mm)
                end_gap_mm (closed end gap, gas network only, optional, default 2 mm)
    [oil]       nu40_cSt  nu100_cSt  density_kg_m3  eta_fixed_mPas (0 = Walther)
    [surface]   ra_ring_um | sigma_ring_um   ra_liner_um | sigma_liner_um   flow_factors
    [contact]   eta_beta_sigma  sigma_over_beta  E_ring_GPa  nu_ring  E_liner_GPa  nu_liner
                mu_s  tau0_MPa
    [liner]     h_initial_um  cell_size_mm  n_samples  T_top_C|T_top_K  T_bottom_C|T_bottom_K
                supply ("film" | "flooded", optional, default "film")
                dead_centre_cells (graded cells at the rings' dead-centre positions, default true)
    [quill]     position  width_mm  volume_per_injection_cm3  cycles_per_injection
                timing_deg  duration_deg                                   (optional)
    [gas]       p_scav_kPa  land_pressure_from_inputs  model ("fractions" | "network")
                discharge_coefficient  land_clearance_mm  gamma            (optional)
    [numerics]  nx  cavitation  p_sat_kPa  max_step_angle_deg  max_step_time_s  dead_centre_window_deg
                dead_centre_step_deg  reversal_window_deg  reversal_step_deg  reversal_step_ratio
                switch_step_deg
                thesis_mode  h0_tol_m  force_rtol  max_iterations
                film ("reynolds" | "mass_conserving" | "mass_conserving_euler", default "reynolds")  (optional)
    [evaporation] model ("off" | "lumped", default "off")  mass_transfer_m_s  molar_mass_kg_mol
                boiling_point_C|boiling_point_K  enthalpy_kJ_mol                       (optional)

Spring pressure from a tangential force ``p_sp = 2 F_tan/(D l0)`` (thesis §1.4,
Table 2.1) or from a total radial load ``p_sp = F/(π D l0)`` (Table 6.1 segment).
Roughness from Ra uses σ = 1.1 Ra (thesis §1.6).  Omitted optional keys take the
dataclass defaults of :mod:`ringpack.model`.  Every error is a
:class:`~ringpack.errors.ModelFileError` naming the file, the key and the range.

Model files are untrusted input (they travel; an FMU reads one through its
``model_file`` parameter), so reading is bounded (:mod:`ringpack.filelimits`:
file sizes, regular files only) and so is what a file can ask for
(:data:`MAX_RINGS`, :data:`MAX_LINER_CELLS`; ``nx``, ``n_samples`` and the
iteration counts have their ranges in :mod:`ringpack.model_limits`).  A
relative ``profile_file`` must lie below the model file's directory (no
``..``, no symbolic link leading out); an absolute one is read as given.
"""
from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ringpack.errors import InputError, ModelFileError
from ringpack.filelimits import MAX_MODEL_BYTES, parse_toml, read_text
from ringpack.model import (ContactSpec, CrankGeometry, EvaporationSpec, GasSpec, LinerSpec, NumericsSpec, OilSpec,
                            PackModel, QuillSpec, RangeError, RingSpec, SurfaceSpec, make_barrel)
from ringpack.profile import BarrelProfile, TabulatedProfile

__all__ = ["load_model", "model_from_toml_string", "model_to_dict", "RA_TO_SIGMA", "MAX_RINGS",
           "MAX_LINER_CELLS"]

#: σ = 1.1 Ra, the thesis's conversion of arithmetic-mean to RMS roughness.
RA_TO_SIGMA = 1.1
#: Most rings a pack file may define (a real pack has 2-6). [-]
MAX_RINGS = 16
#: Most liner cells over the rings' travel, (stroke + pack height) / cell_size. [-]
MAX_LINER_CELLS = 200_000
_REQUIRED = object()
_DEG = math.pi / 180.0
_C0 = 273.15

# section -> field -> alternatives (key, scale, offset): SI = scale * file value + offset
_KEYS = {
    "geometry": {"bore": [("bore_mm", 1e-3, 0)], "crank_radius": [("crank_radius_mm", 1e-3, 0)],
                 "rod_length": [("rod_length_mm", 1e-3, 0)]},
    "oil": {"nu40": [("nu40_cSt", 1e-6, 0)], "nu100": [("nu100_cSt", 1e-6, 0)],
            "density": [("density_kg_m3", 1.0, 0)], "eta_fixed": [("eta_fixed_mPas", 1e-3, 0)]},
    "surface": {"sigma_ring": [("sigma_ring_um", 1e-6, 0), ("ra_ring_um", RA_TO_SIGMA * 1e-6, 0)],
                "sigma_liner": [("sigma_liner_um", 1e-6, 0), ("ra_liner_um", RA_TO_SIGMA * 1e-6, 0)]},
    "contact": {"eta_beta_sigma": [("eta_beta_sigma", 1.0, 0)],
                "sigma_over_beta": [("sigma_over_beta", 1.0, 0)],
                "E_ring": [("E_ring_GPa", 1e9, 0)], "nu_ring": [("nu_ring", 1.0, 0)],
                "E_liner": [("E_liner_GPa", 1e9, 0)], "nu_liner": [("nu_liner", 1.0, 0)],
                "mu_s": [("mu_s", 1.0, 0)], "tau0": [("tau0_MPa", 1e6, 0)]},
    "liner": {"h_initial": [("h_initial_um", 1e-6, 0)], "cell_size": [("cell_size_mm", 1e-3, 0)],
              "n_samples": [("n_samples", 1, 0)],
              "T_top": [("T_top_C", 1.0, _C0), ("T_top_K", 1.0, 0)],
              "T_bottom": [("T_bottom_C", 1.0, _C0), ("T_bottom_K", 1.0, 0)]},
    "quill": {"position": [("position", 1.0, 0)], "width": [("width_mm", 1e-3, 0)],
              "volume_per_injection": [("volume_per_injection_cm3", 1e-6, 0)],
              "cycles_per_injection": [("cycles_per_injection", 1, 0)],
              "timing": [("timing_deg", _DEG, 0)], "duration": [("duration_deg", _DEG, 0)]},
    "gas": {"p_scav": [("p_scav_kPa", 1e3, 0)],
            "discharge_coefficient": [("discharge_coefficient", 1.0, 0)],
            "land_clearance": [("land_clearance_mm", 1e-3, 0)], "gamma": [("gamma", 1.0, 0)]},
    "numerics": {"nx": [("nx", 1, 0)], "p_sat": [("p_sat_kPa", 1e3, 0)],
                 "max_step_angle": [("max_step_angle_deg", _DEG, 0)],
                 "max_step_time": [("max_step_time_s", 1.0, 0)],
                 "dead_centre_window": [("dead_centre_window_deg", _DEG, 0)],
                 "dead_centre_step": [("dead_centre_step_deg", _DEG, 0)],
                 "reversal_window": [("reversal_window_deg", _DEG, 0)],
                 "reversal_step": [("reversal_step_deg", _DEG, 0)],
                 "reversal_step_ratio": [("reversal_step_ratio", 1.0, 0)],
                 "switch_step": [("switch_step_deg", _DEG, 0)], "h0_tol": [("h0_tol_m", 1.0, 0)],
                 "force_rtol": [("force_rtol", 1.0, 0)],
                 "max_iterations": [("max_iterations", 1, 0)]},
    "evaporation": {"mass_transfer_coefficient": [("mass_transfer_m_s", 1.0, 0)],
                    "molar_mass": [("molar_mass_kg_mol", 1.0, 0)],
                    "boiling_point": [("boiling_point_C", 1.0, _C0), ("boiling_point_K", 1.0, 0)],
                    "enthalpy": [("enthalpy_kJ_mol", 1e3, 0)]},
}
_FLAGS = {"surface": ("flow_factors",), "gas": ("land_pressure_from_inputs",),
          "numerics": ("thesis_mode",), "liner": ("dead_centre_cells",)}
_TEXT = {"numerics": ("cavitation", "film"), "liner": ("supply",), "gas": ("model",), "evaporation": ("model",)}
_CLASSES = {"geometry": CrankGeometry, "oil": OilSpec, "surface": SurfaceSpec,
            "contact": ContactSpec, "liner": LinerSpec, "quill": QuillSpec, "gas": GasSpec,
            "numerics": NumericsSpec, "evaporation": EvaporationSpec}
_REQUIRED_KEYS = {"geometry": ("bore", "crank_radius", "rod_length"),
                  "oil": ("nu40", "nu100", "density"), "surface": ("sigma_ring", "sigma_liner"),
                  "contact": ("mu_s",), "liner": ("h_initial", "cell_size")}
_OPTIONAL_SECTIONS = ("quill", "gas", "numerics", "evaporation")
_INTEGERS = {"liner.n_samples", "quill.cycles_per_injection", "numerics.nx", "numerics.max_iterations"}
_RING_KEYS = {"name", "width_mm", "radius_mm", "xh0", "shape", "profile_file", "profile_x_mm",
              "profile_height_um", "p_spring_kPa", "tangential_force_N", "radial_load_N",
              "offset_mm", "pressure_drop", "groove_clearance_mm", "end_gap_mm"}


class _Reader:
    """Reads one model document; remembers which file key gave each SI value."""

    def __init__(self, where: str, base_dir: Path):
        self.where, self.base_dir = where, base_dir
        self.keys: dict[str, tuple[str, float, float]] = {}   # "oil.nu40" -> (file key, scale, offset)

    def fail(self, text: str) -> ModelFileError:
        return ModelFileError(f"{self.where}: {text}")

    def table(self, data: dict, name: str, required: bool = True) -> dict:
        if name not in data:
            if required:
                raise self.fail(f"missing section [{name}]")
            return {}
        if not isinstance(data[name], dict):
            raise self.fail(f"{name} must be a table [{name}], got {data[name]!r}")
        return data[name]

    def unknown(self, table: dict, prefix: str, allowed) -> None:
        extra = sorted(set(table) - set(allowed))
        if extra:
            raise self.fail(f"unknown key {prefix + extra[0]!r} "
                            f"(allowed keys: {', '.join(sorted(allowed))})")

    def number(self, table: dict, prefix: str, canonical: str, alternatives, required: bool,
               integer: bool = False):
        given = [alt for alt in alternatives if alt[0] in table]
        if len(given) > 1:
            raise self.fail(f"give only one of {', '.join(prefix + a[0] for a in given)}")
        if not given:
            if required:
                names = " or ".join(prefix + a[0] for a in alternatives)
                raise self.fail(f"missing required key {names}")
            return _REQUIRED
        key, scale, offset = given[0]
        raw = table[key]
        kind = int if integer else (int, float)
        if isinstance(raw, bool) or not isinstance(raw, kind):
            wanted = "an integer" if integer else "a number"
            raise self.fail(f"{prefix}{key} must be {wanted}, got {raw!r}")
        self.keys[canonical] = (prefix + key, scale, offset)
        if integer:
            return raw
        divisor = 1.0 / scale
        # divide by an exact power of ten (2800 mm -> 2.8 m, not 2.8000000000000003)
        return (raw / round(divisor) if scale < 1.0 and abs(divisor - round(divisor)) < 1e-6 * divisor
                else raw * scale) + offset

    def typed(self, table: dict, prefix: str, key: str, kind: type):
        if key not in table:
            return _REQUIRED
        if not isinstance(table[key], kind):
            raise self.fail(f"{prefix}{key} must be a {kind.__name__}, got {table[key]!r}")
        return table[key]

    def restate(self, exc: ModelFileError, ring: int = 0) -> ModelFileError:
        """Re-word a dataclass error with this file's name, key spelling and units."""
        if not isinstance(exc, RangeError):
            return self.fail(str(exc).replace("ring.", f"ring[{ring}]." if ring else "ring."))
        key = exc.key.replace("ring.", f"ring[{ring}].") if ring else exc.key
        if key in self.keys:
            shown, scale, offset = self.keys[key]
            return exc.restated(self.where, shown, scale, offset, unit="")
        return exc.restated(self.where, f"{key} (default)")

    def section(self, data: dict, name: str):
        table = self.table(data, name, required=name not in _OPTIONAL_SECTIONS)
        prefix, values = f"{name}.", {}
        allowed = [a[0] for alts in _KEYS[name].values() for a in alts]
        self.unknown(table, prefix, allowed + list(_FLAGS.get(name, ())) + list(_TEXT.get(name, ())))
        for field, alternatives in _KEYS[name].items():
            value = self.number(table, prefix, f"{name}.{field}", alternatives,
                                field in _REQUIRED_KEYS.get(name, ()), f"{name}.{field}" in _INTEGERS)
            if value is not _REQUIRED:
                values[field] = value
        for field in _FLAGS.get(name, ()):
            if (value := self.typed(table, prefix, field, bool)) is not _REQUIRED:
                values[field] = value
        for field in _TEXT.get(name, ()):
            if (value := self.typed(table, prefix, field, str)) is not _REQUIRED:
                values[field] = value
        try:
            return _CLASSES[name](**values)
        except ModelFileError as exc:
            raise self.restate(exc) from None

    def profile(self, table: dict, prefix: str, k: int):
        barrel = [key for key in ("width_mm", "radius_mm", "xh0", "shape") if key in table]
        inline = [key for key in ("profile_x_mm", "profile_height_um") if key in table]
        chosen = [bool(barrel), "profile_file" in table, bool(inline)]
        if sum(chosen) != 1:
            raise self.fail(f"ring[{k}] needs exactly one profile: width_mm/radius_mm/xh0[/shape], "
                            f"profile_file, or profile_x_mm + profile_height_um")
        if barrel:
            values = [self.number(table, prefix, f"ring[{k}].{f}", [(key, s, 0)], True)
                      for f, key, s in (("width", "width_mm", 1e-3), ("radius", "radius_mm", 1e-3),
                                        ("xh0", "xh0", 1.0))]
            shape = self.typed(table, prefix, "shape", str)
            try:
                return make_barrel(*values, "circular" if shape is _REQUIRED else shape)
            except ModelFileError as exc:
                raise self.restate(exc, k) from None
        if inline:
            x = self.typed(table, prefix, "profile_x_mm", list)
            f = self.typed(table, prefix, "profile_height_um", list)
            if x is _REQUIRED or f is _REQUIRED:
                raise self.fail(f"{prefix}profile_x_mm and {prefix}profile_height_um go together")
            try:
                return TabulatedProfile(np.asarray(x, float) / 1e3, np.asarray(f, float) / 1e6)
            except (TypeError, ValueError) as exc:        # InputError is a ValueError
                raise self.fail(f"{prefix}profile_x_mm, {prefix}profile_height_um: {exc}") from None
        name = self.typed(table, prefix, "profile_file", str)
        try:
            return TabulatedProfile.from_file(self.profile_path(prefix, name))
        except InputError as exc:
            raise self.fail(f"{prefix}profile_file: {exc}") from None

    def profile_path(self, prefix: str, name: str) -> Path:
        """A profile file: absolute as given, or relative below the model's directory (not ``..``)."""
        path = Path(name)
        if "\0" in name or not name.strip():
            raise self.fail(f"{prefix}profile_file {name!r} is not a file name")
        if path.is_absolute():
            return path
        base = self.base_dir.resolve()
        inside = base / path
        if ".." in path.parts or not inside.resolve().is_relative_to(base):
            raise self.fail(f"{prefix}profile_file {name!r} lies outside the model's directory {base}; "
                            f"give a path below it, or an absolute path")
        return inside

    def ring(self, table, k: int, n: int, bore: float) -> RingSpec:
        prefix = f"ring[{k}]."
        if not isinstance(table, dict):
            raise self.fail(f"ring[{k}] must be a table [[ring]], got {table!r}")
        self.unknown(table, prefix, _RING_KEYS)
        profile = self.profile(table, prefix, k)
        width = profile.width
        spring = self.number(table, prefix, f"ring[{k}].p_spring",
                             [("p_spring_kPa", 1e3, 0), ("tangential_force_N", 2.0 / (bore * width), 0),
                              ("radial_load_N", 1.0 / (math.pi * bore * width), 0)], True)
        offset = self.number(table, prefix, f"ring[{k}].offset", [("offset_mm", 1e-3, 0)], k > 1)
        drop = self.number(table, prefix, f"ring[{k}].pressure_drop", [("pressure_drop", 1.0, 0)], k < n)
        clearance = self.number(table, prefix, f"ring[{k}].groove_clearance",
                                [("groove_clearance_mm", 1e-3, 0)], False)
        gap = self.number(table, prefix, f"ring[{k}].end_gap", [("end_gap_mm", 1e-3, 0)], False)
        name = self.typed(table, prefix, "name", str)
        extra = {} if clearance is _REQUIRED else {"groove_clearance": clearance}
        if gap is not _REQUIRED:
            extra["end_gap"] = gap
        try:
            return RingSpec(f"ring{k}" if name is _REQUIRED else name, profile, spring,
                            0.0 if offset is _REQUIRED else offset, 0.0 if drop is _REQUIRED else drop, **extra)
        except ModelFileError as exc:
            raise self.restate(exc, k) from None

    def model(self, data: dict, path: str) -> PackModel:
        self.unknown(data, "", ("name", "source", "ring", *_KEYS))
        name, source = (self.typed(data, "", key, str) for key in ("name", "source"))
        for key, value in (("name", name), ("source", source)):
            if value is _REQUIRED:
                raise self.fail(f"missing required key {key}")
        parts = {section: self.section(data, section) for section in _KEYS}
        rings = data.get("ring")
        if not isinstance(rings, list) or not rings:
            raise self.fail("missing [[ring]] tables (at least one ring)")
        specs = tuple(self.ring(t, k, len(rings), parts["geometry"].bore)
                      for k, t in enumerate(rings, start=1))
        try:
            model = PackModel(name=name, source=source, path=path, rings=specs, **parts)
        except ModelFileError as exc:
            raise self.restate(exc) from None
        self.check_size(model)
        return model

    def check_size(self, model: PackModel) -> None:
        """The limits that keep a pack's memory bounded: :data:`MAX_RINGS`, :data:`MAX_LINER_CELLS`."""
        if model.n_rings > MAX_RINGS:
            raise self.fail(f"{model.n_rings} [[ring]] tables, at most {MAX_RINGS} are allowed")
        last = model.rings[-1]
        cells = (model.geometry.stroke + last.offset + last.width) / model.liner.cell_size
        if cells > MAX_LINER_CELLS:
            raise self.fail(f"liner.cell_size_mm = {model.liner.cell_size * 1e3:.6g} gives {cells:.3g} liner "
                            f"cells over the rings' travel, at most {MAX_LINER_CELLS} are allowed")


def model_from_toml_string(text: str, source_name: str = "<string>",
                           base_dir: str | os.PathLike | None = None) -> PackModel:
    """Build a :class:`PackModel` from TOML text.

    Parameters
    ----------
    text : str
        The model file's content.
    source_name : str
        Name used in error messages and stored as ``PackModel.path``.
    base_dir : path-like, optional
        Directory that relative ``profile_file`` entries are read from
        (default: the directory of ``source_name``).

    Raises
    ------
    ModelFileError
        Not TOML, unknown/missing key, wrong type or a value out of range.
    """
    if len(text) > MAX_MODEL_BYTES:
        raise ModelFileError(f"{source_name}: model text of {len(text)} characters exceeds the limit of "
                             f"{MAX_MODEL_BYTES} bytes")
    data = parse_toml(text, source_name)
    base = Path(base_dir) if base_dir is not None else Path(source_name).parent
    return _Reader(source_name, base).model(data, source_name)


def load_model(path: str | os.PathLike) -> PackModel:
    """Load and validate a ring-pack model file.

    Parameters
    ----------
    path : str or path-like
        TOML model file (see the module docstring for the layout).

    Raises
    ------
    ModelFileError
        Missing or unreadable file, or any invalid content (message names file and key).
    """
    name = os.fspath(path)
    try:
        text = read_text(name, MAX_MODEL_BYTES)
    except FileNotFoundError:
        raise ModelFileError(f"{name}: model file not found") from None
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"{name}: model file cannot be read: {exc}") from None
    return model_from_toml_string(text, name, Path(name).parent)


def _plain(value):
    """JSON-able copy: dataclasses to dicts, profiles tagged with their kind, arrays to lists."""
    if isinstance(value, BarrelProfile):
        return {"kind": "barrel", **{f.name: getattr(value, f.name) for f in dataclasses.fields(value)}}
    if isinstance(value, TabulatedProfile):
        return {"kind": "tabulated", "width": value.width,
                "x": value.x_nodes.tolist(), "f": value.f_nodes.tolist()}
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def model_to_dict(model: PackModel) -> dict:
    """The model as a JSON-able dict, SI units (for MCAP metadata).

    Parameters
    ----------
    model : PackModel
        Model to describe.
    """
    return _plain(model)
