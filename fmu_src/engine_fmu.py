"""Engine: the one-cylinder engine model as an FMI 2.0 co-simulation slave (pythonfmu).

A thin adapter over :class:`enginemodel.EngineSimulator` through
:class:`fmi_support.rowslave.RowSlave`: the interface is the rows of
:mod:`enginemodel.interface` (``ENGINE_INPUTS``, ``ENGINE_OUTPUTS``,
``ENGINE_PARAMETERS``) plus ``model_file``; parameter start values come from
the engine model bundled at build time.  The module name ``engine_fmu`` is
unique among the project's FMUs.
"""
import os

from fmi_support import embed

embed.activate(os.path.dirname(os.path.abspath(__file__)), modules=("numpy",))

from enginemodel import (ENGINE_INPUTS, ENGINE_OUTPUTS, ENGINE_PARAMETERS,  # noqa: E402
                         EngineSimulator, load_engine_params)
from enginemodel.interface import ENGINE_OUTPUT_TYPES  # noqa: E402
from enginemodel.parameters import ENGINE_FIELDS  # noqa: E402
from fmi_support.rowslave import RowSlave  # noqa: E402


class Engine(RowSlave):
    """Crosshead two-stroke engine, one cylinder: speed lag, kinematics, cylinder pressure."""

    author = "ringpack-twin"
    description = ("One cylinder of a crosshead two-stroke engine: propeller-law speed with a "
                   "first-order lag, crank kinematics, cylinder pressure cycle, liner temperatures")
    input_rows = ENGINE_INPUTS
    output_rows = ENGINE_OUTPUTS
    output_types = ENGINE_OUTPUT_TYPES
    parameter_rows = ENGINE_PARAMETERS
    fields = ENGINE_FIELDS

    def load_params(self, path):
        return load_engine_params(path)

    def make_simulator(self, params):
        return EngineSimulator(params)

    def advance(self, simulator, inputs, step_size):
        (load,) = inputs
        return simulator.step(load, step_size)
