"""Slave for models whose interface comes as rows (Engine, Lubricator).

The model package lists its variables once as rows (``enginemodel.interface``):

* inputs ``(name, unit, description, start, min, max)``,
* outputs ``(name, unit, description)`` in the order of the outputs dataclass,
  with ``output_types`` naming those that are not Real (counters: Integer),
* parameters ``(name, unit, description, default, min, max)``, the Python
  type of the value giving the FMI type.

Units are in the model package's notation; :func:`fmi_support.units.fmi_unit`
gives the FMI unit, the scale of the value and the display unit (``-`` becomes
``1``; a parameter in ``%`` becomes a fraction ``1`` shown in %, scaled when it
crosses the interface).

:class:`RowSlave` turns them into the interface (parameter start values from
the model file bundled at build time, plus a ``model_file`` String parameter),
builds the simulator at initialisation and steps it once per communication
step -- these models are integrated exactly, so no sub-stepping.  A subclass
names the rows and supplies four small hooks.
"""
from __future__ import annotations

import os
from abc import abstractmethod
from operator import attrgetter

from enginemodel._fields import flat_items  # the row declarations this base serves

from .interface import CASTS, Variable, parameter, real_input, string_parameter, typed_output
from .slave import SupportSlave
from .units import fmi_unit

__all__ = ["RowSlave"]


class RowSlave(SupportSlave):
    """SupportSlave over input/output/parameter rows; see the module docstring."""

    #: Rows, set by the subclass.
    input_rows: tuple = ()
    output_rows: tuple = ()
    parameter_rows: tuple = ()
    output_types: dict = {}  # {output name: "Integer" | "Boolean"}; the others are Real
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
        self.bundled = self.load_params(os.path.join(self.resources, self.manifest["model_file"]))
        starts = self.flat_values(self.bundled)
        v: list[Variable] = []
        for name, unit, text, start, lo, hi in self.input_rows:
            fmi, scale, display = fmi_unit(unit)
            v.append(real_input(name, fmi, _bare(text), start * scale, _scaled(lo, scale),
                                _scaled(hi, scale), display_unit=display))
        v.append(string_parameter("model_file", f"{type(self).__name__} model file (TOML) read at "
                                  "initialisation; empty = the model bundled at build time"))
        self._parameter_vr, self._scale = {}, {}
        for name, unit, text, _, lo, hi in self.parameter_rows:
            value = starts[name]
            fmi, scale, display = fmi_unit(unit) if type(value) is float else (unit, 1.0, None)
            self._parameter_vr[name], self._scale[name] = len(v), scale
            v.append(parameter(name, fmi, _bare(text), value * scale if scale != 1.0 else value,
                               _scaled(lo, scale), _scaled(hi, scale), display))
        self._vr_out = len(v)
        for name, unit, text in self.output_rows:
            fmi, _, display = fmi_unit(unit)
            v.append(typed_output(name, self.output_types.get(name, "Real"), fmi, _bare(text), display))
        self._vr_inputs = tuple(range(len(self.input_rows)))
        self._out_fields = attrgetter(*(name for name, _, _ in self.output_rows))
        self._casts = tuple((self._vr_out + i, CASTS[self.output_types[name]])
                            for i, (name, _, _) in enumerate(self.output_rows) if name in self.output_types)
        self.sim = None
        return tuple(v)

    def initialize(self, parameters, set_by_host):
        path = parameters["model_file"].strip()
        params = self.bundled if not path else self.load_params(path)
        overrides = {}
        for name in set_by_host & self._parameter_vr.keys():
            value = parameters[name]
            if value == self.variables[self._parameter_vr[name]].start:
                continue  # the start value changes nothing (and does not override another model file)
            scale = self._scale[name]
            overrides[name] = value / scale if scale != 1.0 else value
        if overrides:
            params = params.replace(overrides, where="FMU parameters")
        self.params = params
        self.sim = self.make_simulator(params)
        self._write(self.sim.outputs())

    def _write(self, outputs) -> None:
        fields = self._out_fields(outputs)   # the outputs dataclasses hold floats
        values = self.values
        values[self._vr_out:self._vr_out + len(fields)] = fields
        for vr, cast in self._casts:         # counters: whole-valued floats -> Integer
            values[vr] = cast(values[vr])

    def step(self, current_time, step_size):
        values = self.values
        inputs = tuple(values[i] for i in self._vr_inputs)
        self._write(self.advance(self.sim, inputs, step_size))


def _bare(text: str) -> str:
    """A row's description without its trailing ``[unit]`` (the Variable appends the FMI unit)."""
    return text.rsplit(" [", 1)[0]


def _scaled(x, scale: float):
    return None if x is None else x * scale
