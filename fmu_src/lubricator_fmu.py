"""Lubricator: the electronic cylinder lubricator as an FMI 2.0 co-simulation slave (pythonfmu).

A thin adapter over :class:`enginemodel.LubricatorSimulator` through
:class:`fmi_support.rowslave.RowSlave`: the interface is the rows of
:mod:`enginemodel.interface` (``LUBRICATOR_INPUTS``, ``LUBRICATOR_OUTPUTS``,
``LUBRICATOR_PARAMETERS``) plus ``model_file``; parameter start values come
from the lubricator model bundled at build time.  The module name
``lubricator_fmu`` is unique among the project's FMUs.
"""
import os

from fmi_support import embed

embed.activate(os.path.dirname(os.path.abspath(__file__)), modules=("numpy",))

from enginemodel import (LUBRICATOR_INPUTS, LUBRICATOR_OUTPUTS, LUBRICATOR_PARAMETERS,  # noqa: E402
                         LubricatorSimulator, load_lubricator_params)
from enginemodel.interface import LUBRICATOR_OUTPUT_TYPES  # noqa: E402
from enginemodel.lubricator_parameters import LUBRICATOR_FIELDS  # noqa: E402
from fmi_support.rowslave import RowSlave  # noqa: E402


class Lubricator(RowSlave):
    """Electronically timed cylinder lubricator (Alpha type): feed rate, injection timing."""

    author = "ringpack-twin"
    description = ("Electronic cylinder lubricator: feed rate in g/kWh (fixed or sulphur-dependent), "
                   "delivered every n cycles at a crank-angle timing")
    input_rows = LUBRICATOR_INPUTS
    output_rows = LUBRICATOR_OUTPUTS
    output_types = LUBRICATOR_OUTPUT_TYPES
    parameter_rows = LUBRICATOR_PARAMETERS
    fields = LUBRICATOR_FIELDS

    def load_params(self, path):
        return load_lubricator_params(path)

    def make_simulator(self, params):
        return LubricatorSimulator(params)

    def advance(self, simulator, inputs, step_size):
        crank_angle, shaft_power, load = inputs
        return simulator.step(crank_angle, shaft_power, load, step_size)
