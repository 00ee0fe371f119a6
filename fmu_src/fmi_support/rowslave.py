"""Slave for models whose interface comes as rows (Engine, Lubricator).

The model package lists its variables once as rows (``enginemodel.interface``):

* inputs ``(name, unit, description, start, min, max)``,
* outputs ``(name, unit, description)`` in the order of the outputs dataclass,
* parameters ``(name, unit, description, default, min, max)``, the Python
  type of the value giving the FMI type.

:class:`RowSlave` turns them into the interface (parameter start values from
the model file bundled at build time, plus a ``model_file`` String parameter),
builds the simulator at initialisation and steps it once per communication
step -- these models are integrated exactly, so no sub-stepping.  A subclass
names the rows and supplies four small hooks.
"""
from __future__ import annotations

import json
import os
from abc import abstractmethod
from operator import attrgetter

from enginemodel._fields import flat_items  # the row declarations this base serves

from .embed import MANIFEST
from .interface import Variable, parameter, real_input, real_output, string_parameter
from .slave import SupportSlave

__all__ = ["RowSlave"]


class RowSlave(SupportSlave):
    """SupportSlave over input/output/parameter rows; see the module docstring."""

    #: Rows, set by the subclass.
    input_rows: tuple = ()
    output_rows: tuple = ()
    parameter_rows: tuple = ()
    fields: tuple = ()  # the parameter Field declarations (enginemodel._fields)

    @abstractmethod
    def load_params(self, path: str):
        """Read a model file into the model's parameter object."""

    def flat_values(self, params) -> dict:
        """``{flat parameter name: SI value}`` of a parameter object (its ``fields``)."""
        values = {f.name: getattr(params, f.name) for f in self.fields}
        return {flat: value for flat, _, value in flat_items(self.fields, values)}

    @abstractmethod
    def make_simulator(self, params):
        """A fresh simulator for the parameters."""

    @abstractmethod
    def advance(self, simulator, inputs: tuple, step_size: float):
        """Step the simulator over ``step_size`` [s] with ``inputs`` (row order); return its outputs."""

    def build_interface(self):
        with open(os.path.join(self.resources, MANIFEST), encoding="utf-8") as fh:
            manifest = json.load(fh)
        self.bundled = self.load_params(os.path.join(self.resources, manifest["model_file"]))
        starts = self.flat_values(self.bundled)
        v: list[Variable] = [real_input(name, unit, text.rsplit(" [", 1)[0], start, lo, hi)
                             for name, unit, text, start, lo, hi in self.input_rows]
        v.append(string_parameter("model_file", f"{type(self).__name__} model file (TOML) read at "
                                  "initialisation; empty = the model bundled at build time"))
        for name, unit, text, _, lo, hi in self.parameter_rows:
            value = starts[name]
            real_unit = "1" if unit == "-" and type(value) is float else unit
            v.append(parameter(name, real_unit, text.rsplit(" [", 1)[0], value, lo, hi))
        v += [real_output(name, unit, text.rsplit(" [", 1)[0]) for name, unit, text in self.output_rows]
        self._vr_inputs = tuple(range(len(self.input_rows)))
        self._vr_out = len(v) - len(self.output_rows)
        self._out_fields = attrgetter(*(name for name, _, _ in self.output_rows))
        self._parameter_vr = {name: len(self.input_rows) + 1 + i
                              for i, (name, *_rest) in enumerate(self.parameter_rows)}
        self.sim = None
        return tuple(v)

    def initialize(self, parameters, set_by_host):
        path = parameters["model_file"].strip()
        params = self.bundled if not path else self.load_params(path)
        overrides = {}
        for name in set_by_host & self._parameter_vr.keys():
            value = parameters[name]
            if path and value == self.variables[self._parameter_vr[name]].start:
                continue  # a host writing back the bundled start value does not override another file
            overrides[name] = value
        if overrides:
            params = params.replace(overrides, where="FMU parameters")
        self.params = params
        self.sim = self.make_simulator(params)
        self._write(self.sim.outputs())

    def _write(self, outputs) -> None:
        fields = self._out_fields(outputs)   # the outputs dataclasses hold floats
        self.values[self._vr_out:self._vr_out + len(fields)] = fields

    def step(self, current_time, step_size):
        values = self.values
        inputs = tuple(values[i] for i in self._vr_inputs)
        self._write(self.advance(self.sim, inputs, step_size))
