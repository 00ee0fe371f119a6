"""ringpack — piston ring-pack lubrication solver for large two-stroke diesel engines.

Pure physics (never imports pythonfmu, fmpy or mcap). Public API:

- :func:`load_model`, :func:`model_from_toml_string`, :func:`apply_overrides`,
  :func:`override_names` — frozen, validated model dataclasses from TOML;
- :class:`BarrelProfile`, :class:`TabulatedProfile` — running-face profiles;
- :func:`solve_film` — one film at a prescribed h0 (validation, studies);
- :class:`PackSimulator` with :class:`PackInputs` → :class:`PackOutputs`;
- :func:`simulate` — whole cycles at constant speed;
- errors :class:`RingPackError`, :class:`ModelFileError`, :class:`InputError`,
  :class:`ConvergenceError`.

Everything is SI inside; see physics.md for the model and README.md for use.
"""
import importlib

#: Public name -> the module defining it. Imported on first use (PEP 562), so that
#: ``ringpack.errors`` or ``ringpack.kinematics`` (what the engine model uses) do not
#: load the compiled solver.
_PUBLIC = {
    "ConvergenceError": "errors", "InputError": "errors", "ModelFileError": "errors", "RingPackError": "errors",
    "FilmResult": "film", "solve_film": "film", "PackModel": "model",
    "load_model": "model_io", "model_from_toml_string": "model_io", "model_to_dict": "model_io",
    "apply_overrides": "model_overrides", "override_names": "model_overrides",
    "PACK_OUTPUTS": "outputs", "RING_OUTPUTS": "outputs", "PackInputs": "outputs", "PackOutputs": "outputs",
    "RingOutputs": "outputs", "PackSimulator": "pack", "PackState": "pack",
    "BarrelProfile": "profile", "TabulatedProfile": "profile",
    "SimulationResult": "simulation", "simulate": "simulation",
}


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'ringpack' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))


__version__ = "0.1.0"

__all__ = sorted(_PUBLIC)
