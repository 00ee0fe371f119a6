"""Scalar parameter overrides of a :class:`~ringpack.model.PackModel` (the FMU's parameters).

:func:`override_names` lists the legal names for one model -- name, unit,
description, current value, min, max -- and the FMU builds its scalar
parameters from that list; :func:`apply_overrides` returns a new, validated
model (``dataclasses.replace``; the input model is never changed).

Names (SI units): ``bore crank_radius rod_length``,
``ring[k].width ring[k].radius ring[k].xh0`` (barrel rings only),
``ring[k].p_spring ring[k].offset ring[k].groove_clearance``, ``oil.nu40 oil.nu100 oil.density
oil.eta_fixed``, ``roughness.sigma`` (both surfaces scaled, their ratio kept),
``liner.h_initial quill.position quill.width nx max_step_angle``,
``cavitation`` (index into :data:`~ringpack.model.CAVITATION_MODELS`: 0
half-sommerfeld, 1 reynolds, 2 open-end), ``liner.supply`` (index into
:data:`~ringpack.model.SUPPLY_MODES`: 0 film, 1 flooded) and ``thesis_mode`` (0/1).
"""
from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

from ringpack.errors import ModelFileError
from ringpack.model import (CAVITATION_MODELS, LIMITS, SUPPLY_MODES, Limit, PackModel, RangeError, RingSpec,
                            check, make_barrel)
from ringpack.profile import BarrelProfile

__all__ = ["OverrideParameter", "override_names", "apply_overrides"]

_WHERE = "override"

# override name -> (canonical LIMITS key, description); "ring." entries exist for every k
_PACK = {
    "bore": ("geometry.bore", "Cylinder bore D"),
    "crank_radius": ("geometry.crank_radius", "Crank radius R (stroke/2)"),
    "rod_length": ("geometry.rod_length", "Connecting-rod length L (> R)"),
}
_RING = {
    "width": ("ring.width", "Width l0 of the running face (barrel rings)"),
    "radius": ("ring.radius", "Barrel radius of curvature r (> max(xh0, 1-xh0)*l0)"),
    "xh0": ("ring.xh0", "Position of the profile minimum, fraction of the width from the top edge"),
    "p_spring": ("ring.p_spring", "Elastic spring pressure p_sp"),
    "offset": ("ring.offset", "Distance of the top edge below the piston-crown reference"),
    "groove_clearance": ("ring.groove_clearance", "Radial travel to the groove root: the film of a collapsed ring"),
}
_REST = {
    "oil.nu40": ("oil.nu40", "Kinematic viscosity at 40 degC (Walther fit)"),
    "oil.nu100": ("oil.nu100", "Kinematic viscosity at 100 degC (Walther fit)"),
    "oil.density": ("oil.density", "Oil density"),
    "oil.eta_fixed": ("oil.eta_fixed", "Fixed dynamic viscosity, 0 = Walther from nu40/nu100"),
    "roughness.sigma": ("surface.sigma", "Composite RMS roughness sigma (ring/liner ratio kept)"),
    "liner.h_initial": ("liner.h_initial", "Initial flat liner oil film"),
    "liner.supply": ("liner.supply", "Oil supply of the leading edges: 0 film (mass conserving), 1 flooded"),
    "quill.position": ("quill.position", "Quill height I = y_I/S below TDC"),
    "quill.width": ("quill.width", "Base width of the injected oil triangle"),
    "nx": ("numerics.nx", "Nodes across the wetted length of a ring"),
    "max_step_angle": ("numerics.max_step_angle", "Largest internal crank-angle step"),
    "cavitation": ("numerics.cavitation",
                   "Trailing-edge condition: 0 half-sommerfeld, 1 reynolds, 2 open-end"),
    "thesis_mode": ("numerics.thesis_mode",
                    "1 = oil accumulated at inner faces is lost at reversal, as in the thesis"),
}
_SWITCHES = {"numerics.cavitation": Limit(0, len(CAVITATION_MODELS) - 1),
             "numerics.thesis_mode": Limit(0, 1), "liner.supply": Limit(0, len(SUPPLY_MODES) - 1)}
_INTEGERS = {"numerics.nx", "numerics.cavitation", "numerics.thesis_mode", "liner.supply"}


class OverrideParameter(NamedTuple):
    """One legal override: ``name, unit, description, value, min, max`` (SI)."""

    name: str
    unit: str
    description: str
    value: float
    min: float
    max: float


def _table(model: PackModel) -> dict[str, tuple[str, str]]:
    """Override name -> (canonical key, description) for this model."""
    names = dict(_PACK)
    for k, ring in enumerate(model.rings, start=1):
        for field, (canonical, text) in _RING.items():
            if field in ("width", "radius", "xh0") and not isinstance(ring.profile, BarrelProfile):
                continue
            names[f"ring[{k}].{field}"] = (canonical, f"{text}, ring {k}")
    names.update(_REST)
    return names


def _current(model: PackModel, name: str) -> float:
    """Present value of an override parameter. [SI]"""
    if name.startswith("ring["):
        k, field = int(name[5:name.index("]")]), name.split(".", 1)[1]
        ring = model.rings[k - 1]
        owner = ring.profile if field in ("width", "radius", "xh0") else ring
        return float(getattr(owner, field))
    if name in _PACK:
        return getattr(model.geometry, name)
    if name == "roughness.sigma":
        return model.surface.sigma
    if name == "cavitation":
        return float(CAVITATION_MODELS.index(model.numerics.cavitation))
    if name == "liner.supply":
        return float(SUPPLY_MODES.index(model.liner.supply))
    if name in ("nx", "max_step_angle", "thesis_mode"):
        return float(getattr(model.numerics, name))
    section, field = name.split(".")
    return float(getattr(getattr(model, section), field))


def _bounds(model: PackModel, name: str, canonical: str) -> tuple[float, float]:
    """(min, max) valid with every other parameter at its present value. [SI]"""
    limit = _SWITCHES.get(canonical) or LIMITS[canonical]
    lo, hi = limit.lo, limit.hi
    if name.startswith("ring["):
        k = int(name[5:name.index("]")])
        ring, field = model.rings[k - 1], name.split(".", 1)[1]
        if field == "width":
            lo = 4.0 * model.liner.cell_size
        elif field == "radius":
            lo = max(ring.profile.xh0, 1.0 - ring.profile.xh0, 0.5) * ring.width
        elif field == "offset" and k > 1:
            lo = model.rings[k - 2].offset + model.rings[k - 2].width
    elif name == "rod_length":
        lo = model.geometry.crank_radius
    elif name == "oil.nu40":
        lo = model.oil.nu100
    elif name == "oil.nu100":
        hi = model.oil.nu40
    elif name == "quill.width":
        lo, hi = 2.0 * model.liner.cell_size, model.geometry.stroke
    return float(lo), float(hi)


def override_names(model: PackModel) -> list[OverrideParameter]:
    """The legal override parameters of ``model`` (rings k = 1..N), in a stable order.

    Parameters
    ----------
    model : PackModel
        Model whose parameters are listed; ``value`` is its present value.
    """
    out = []
    for name, (canonical, text) in _table(model).items():
        unit = "-" if canonical in _SWITCHES else LIMITS[canonical].unit
        out.append(OverrideParameter(name, unit, f"{text} [{unit}]", _current(model, name),
                                     *_bounds(model, name, canonical)))
    return out


def _public(key: str, ring: int = 0) -> str:
    """Override name for a canonical key of a validation error."""
    if ring and key.startswith("ring."):
        return f"ring[{ring}].{key[5:]}"
    for table in (_PACK, _REST):
        for name, (canonical, _) in table.items():
            if canonical == key:
                return name
    return key


def _reworded(exc: ModelFileError, ring: int = 0) -> ModelFileError:
    if isinstance(exc, RangeError):
        return exc.restated(_WHERE, _public(exc.key, ring))
    return ModelFileError(f"{_WHERE}: {exc}")


def _ring(spec: RingSpec, changes: dict, k: int, cell_size: float) -> RingSpec:
    if not changes:
        return spec
    profile = spec.profile
    shape = {f: changes.pop(f) for f in ("width", "radius", "xh0") if f in changes}
    if shape:
        width = shape.get("width", profile.width)
        check("ring.width", width, Limit(4.0 * cell_size, LIMITS["ring.width"].hi, "m"),
              note=f"at least four liner cells, liner.cell_size = {cell_size:.6g} m")
        profile = make_barrel(width, shape.get("radius", profile.radius),
                              shape.get("xh0", profile.xh0), profile.shape)
    return replace(spec, profile=profile, **changes)


def apply_overrides(model: PackModel, overrides: dict[str, float]) -> PackModel:
    """A new model with scalar parameters replaced, validated like a model file.

    Parameters
    ----------
    model : PackModel
        Base model (unchanged).
    overrides : dict of str to float
        Override name (see :func:`override_names`) to value. [SI]

    Raises
    ------
    ModelFileError
        Unknown name, or a value out of its range; the message names the
        parameter, the value and the allowed range.
    """
    table = _table(model)
    sections: dict[str, dict] = {s: {} for s in ("geometry", "oil", "liner", "quill", "numerics")}
    rings: dict[int, dict] = {k: {} for k in range(1, model.n_rings + 1)}
    sigma = None
    for name, raw in overrides.items():
        if name not in table:
            raise ModelFileError(f"{_WHERE}: unknown parameter {name!r} for model {model.name!r} "
                                 f"(legal: {', '.join(table)})")
        canonical = table[name][0]
        try:
            value = check(name, raw, _SWITCHES.get(canonical) or LIMITS[canonical],
                          integer=canonical in _INTEGERS)
        except RangeError as exc:
            raise exc.restated(_WHERE, name) from None
        except ModelFileError as exc:
            raise ModelFileError(f"{_WHERE}: {exc}") from None
        section, field = canonical.split(".")
        if name.startswith("ring["):
            rings[int(name[5:name.index("]")])][field] = value
        elif canonical == "surface.sigma":
            sigma = value
        elif field == "cavitation":
            sections["numerics"][field] = CAVITATION_MODELS[value]
        elif field == "thesis_mode":
            sections["numerics"][field] = bool(value)
        elif canonical == "liner.supply":
            sections["liner"][field] = SUPPLY_MODES[value]
        else:
            sections[section][field] = value
    k = 0
    try:
        parts = {s: replace(getattr(model, s), **changes) for s, changes in sections.items()}
        cell = parts["liner"].cell_size
        new_rings = []
        for k in rings:
            new_rings.append(_ring(model.rings[k - 1], rings[k], k, cell))
        k = 0
        surface = model.surface
        if sigma is not None:
            factor = sigma / surface.sigma
            surface = replace(surface, sigma_ring=surface.sigma_ring * factor,
                              sigma_liner=surface.sigma_liner * factor)
        return replace(model, rings=tuple(new_rings), surface=surface, **parts)
    except ModelFileError as exc:
        raise _reworded(exc, k) from None
