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
from .errors import ConvergenceError, InputError, ModelFileError, RingPackError
from .film import FilmResult, solve_film
from .model import PackModel
from .model_io import load_model, model_from_toml_string, model_to_dict
from .model_overrides import apply_overrides, override_names
from .outputs import PACK_OUTPUTS, RING_OUTPUTS, PackInputs, PackOutputs, RingOutputs
from .pack import PackSimulator, PackState
from .profile import BarrelProfile, TabulatedProfile
from .simulate import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "BarrelProfile", "ConvergenceError", "FilmResult", "InputError", "ModelFileError", "PACK_OUTPUTS",
    "PackInputs", "PackModel", "PackOutputs", "PackSimulator", "PackState", "RING_OUTPUTS",
    "RingOutputs", "RingPackError", "SimulationResult", "TabulatedProfile", "apply_overrides",
    "load_model", "model_from_toml_string", "model_to_dict", "override_names", "simulate", "solve_film",
]
