"""RingPack: the ring-pack solver as an FMI 2.0 co-simulation slave (pythonfmu).

A thin adapter over :class:`ringpack.pack.PackSimulator`: it lists the
interface once (:func:`ringpack_interface`, built from the bundled model, the
solver's ``RING_OUTPUTS``/``PACK_OUTPUTS`` and ``override_names``), maps FMI
variables to :class:`~ringpack.outputs.PackInputs`, sub-steps every
communication step to at most ``max_step_angle`` (and the model's
``max_step_time``; on the crank-angle grid when the step starts and ends on it,
:func:`fmi_support.substep.grid_substeps`), and lets :class:`fmi_support.slave.SupportSlave` turn
failures into logged ``fmi2Discard``.

The module name ``ringpack_fmu`` is unique among the project's FMUs: pythonfmu
imports the slave module by name, and two FMUs whose modules share a name run
one module's code in one process.
"""
import os

from fmi_support import embed

embed.activate(os.path.dirname(os.path.abspath(__file__)), modules=("numpy", "numba"))

import math  # noqa: E402  (numpy & co. become importable only after embed.activate)
from dataclasses import replace  # noqa: E402
from operator import attrgetter  # noqa: E402

from fmi_support.interface import (CASTS, Variable, calculated_parameter, parameter,  # noqa: E402
                                   real_input, string_parameter, typed_output)
from fmi_support.slave import SupportSlave  # noqa: E402
from fmi_support.substep import grid_substeps, substep_angles, substep_count  # noqa: E402
from fmi_support.units import default_display_unit  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402
from ringpack._jit import cache_choice  # noqa: E402
from ringpack.errors import ModelFileError  # noqa: E402
from ringpack.filelimits import MAX_STATE_BYTES, read_bytes  # noqa: E402
from ringpack.model import EVAPORATION_MODELS, GAS_MODELS, LIMITS  # noqa: E402
from ringpack.model_io import load_model  # noqa: E402
from ringpack.model_overrides import apply_overrides, override_names  # noqa: E402
from ringpack.outputs import (FMI_TYPES, GAS_LAND_OUTPUT, GAS_OUTPUTS, OIL_OUTPUTS, PACK_OUTPUTS,  # noqa: E402
                              RING_OUTPUTS, PackInputs)
from ringpack.pack import PackSimulator  # noqa: E402

P_MAX = 5e7          # highest accepted pressure input [Pa]
OMEGA_MAX = 400.0    # highest accepted |crank speed| [rad/s] (~3800 rpm)
Q_INJ_MAX = 1e-3     # highest accepted lubricator flow [m3/s]
T_RANGE = (200.0, 800.0)  # accepted liner temperatures [K] (the solver's validity range)
INTEGER_PARAMETERS = ("nx", "cavitation")
BOOLEAN_PARAMETERS = ("thesis_mode",)
FILM = "um"          # display unit of film thicknesses (ring h_* outputs, liner.h[j])


def _override_variable(o) -> Variable:
    """FMI parameter for one ``override_names`` entry (SI; '-' written as '1' on Reals)."""
    text = o.description.rsplit(" [", 1)[0]
    if o.name in BOOLEAN_PARAMETERS:
        return parameter(o.name, "-", text, bool(o.value))
    if o.name in INTEGER_PARAMETERS:
        return parameter(o.name, "-", text, int(round(o.value)), o.min, o.max)
    unit = "1" if o.unit == "-" else o.unit
    var = parameter(o.name, unit, text, float(o.value), o.min, o.max,
                    default_display_unit(unit, float(o.value)))
    return replace(var, nominal=abs(var.start) or None)


RING_TYPES = {name: FMI_TYPES.get(name, "Real") for name, _, _ in RING_OUTPUTS}
PACK_TYPES = {name: FMI_TYPES.get(name, "Real") for name, _, _ in PACK_OUTPUTS}


def _output(name, field, fmi_type, unit, text) -> Variable:
    display = FILM if field.startswith("h_") else default_display_unit(unit)
    return typed_output(name, fmi_type, unit, text.rsplit(" [", 1)[0], display)


def ringpack_interface(model) -> tuple[Variable, ...]:
    """The RingPack interface for a model: inputs, parameters, outputs (value-reference order).

    Parameters
    ----------
    model : ringpack.model.PackModel
        The bundled model; fixes N (rings) and M (liner samples) and the start values.
    """
    n, m = model.n_rings, model.liner.n_samples
    p0 = model.gas.p_scav
    v = [
        real_input("crank_angle", "rad", "Crank angle at the start of the communication step, "
                   "0 = TDC, continuous (not wrapped)", 0.0, nominal=1.0, display_unit="deg"),
        real_input("crank_speed", "rad/s", "Crank speed, negative astern, 0 = stopped", 0.0,
                   -OMEGA_MAX, OMEGA_MAX, nominal=10.0, display_unit="rev/min"),
        real_input("p_cyl", "Pa", "Cylinder gas pressure above ring 1, absolute", p0, 0.0, P_MAX, 1e6,
                   "bar"),
        real_input("p_scav", "Pa", "Pressure below the ring pack (scavenge air), absolute", p0,
                   0.0, P_MAX, 1e5, "bar"),
        real_input("T_liner_top", "K", "Liner temperature at the top of the stroke", model.liner.T_top,
                   *T_RANGE, 400.0, "degC"),
        real_input("T_liner_bottom", "K", "Liner temperature at the bottom of the stroke",
                   model.liner.T_bottom, *T_RANGE, 400.0, "degC"),
        real_input("q_inj", "m3/s", "Lubricator oil flow, mean over the communication step", 0.0,
                   0.0, Q_INJ_MAX, 1e-6, "cm3/s"),
    ]
    v += [real_input(f"p_land[{k}]", "Pa", f"Pressure between ring {k} and ring {k + 1}, absolute "
                     "(used when land_pressure_from_inputs is true)", p0, 0.0, P_MAX, 1e6, "bar")
          for k in range(1, n)]
    v.append(string_parameter("model_file", "Ring-pack model file (TOML) read at initialisation; "
                              "empty = the model bundled at build time"))
    v.append(parameter("land_pressure_from_inputs", "-", "True: inter-ring pressures are the p_land[k] "
                       "inputs; false: pressure-drop model of the model file",
                       bool(model.gas.land_pressure_from_inputs)))
    v += [_override_variable(o) for o in override_names(model)]
    for k in range(1, n + 1):
        v += [_output(f"ring[{k}].{name}", name, RING_TYPES[name], unit, f"Ring {k}: {text}")
              for name, unit, text in RING_OUTPUTS]
    v += [_output(name, name, PACK_TYPES[name], unit, text) for name, unit, text in PACK_OUTPUTS]
    v += [calculated_parameter(f"liner.y[{j}]", "m", f"Height of liner sample {j} below the top ring's "
                               "position at TDC (fixed by the model)", "mm") for j in range(1, m + 1)]
    v += [typed_output(f"liner.h[{j}]", "Real", "m", f"Liner oil film thickness at liner.y[{j}]", FILM)
          for j in range(1, m + 1)]
    # last, so that every earlier value reference stays as it was
    v.append(string_parameter("initial_state", "Saved ring-pack state (a run-in's save_state) to start from: "
                              "its films, liner and banks, the counters from zero; empty = the model's "
                              "start-up film"))
    v.append(string_parameter("save_state", "File the ring-pack state is written to at fmi2Terminate (a "
                              "warm start for initial_state); empty = none"))
    v += gas_interface(model)
    v += evaporation_interface(model)
    return tuple(v)


#: The evaporation model's real parameters (``evaporation.<name>``) and their descriptions.
EVAPORATION_PARAMETERS = (
    ("mass_transfer_coefficient", "Gas-side mass-transfer coefficient k_g of the liner film above the top ring "
                                  "(evaporation)"),
    ("molar_mass", "Molar mass of the lumped oil (evaporation)"),
    ("boiling_point", "Normal boiling point of the lumped oil, Clausius-Clapeyron (evaporation)"),
    ("enthalpy", "Enthalpy of vaporisation of the lumped oil (evaporation)"),
)


def evaporation_interface(model) -> list[Variable]:
    """The evaporation model's parameters and the oil-sink outputs (appended after the gas network's)."""
    ev = model.evaporation
    v = [parameter("evaporation.model", "-", "Oil lost by evaporation from the liner film above the top ring: "
                   "0 off, 1 lumped pseudo-component (Clausius-Clapeyron)", EVAPORATION_MODELS.index(ev.model), 0,
                   len(EVAPORATION_MODELS) - 1)]
    for name, text in EVAPORATION_PARAMETERS:
        lim = LIMITS[f"evaporation.{name}"]
        value = float(getattr(ev, name))
        v.append(parameter(f"evaporation.{name}", lim.unit, text, value, lim.lo, lim.hi,
                           default_display_unit(lim.unit, value)))
    v += [_output(name, name, "Real", unit, text) for name, unit, text in OIL_OUTPUTS]
    return v


def gas_interface(model) -> list[Variable]:
    """The gas network's parameters and outputs (appended last: no earlier value reference moves)."""
    gas = model.gas
    v = [parameter("gas.model", "-", "Gas between the rings: 0 pressure drops of the model file (fractions), "
                   "1 gas network (land volumes, end-gap orifices)", GAS_MODELS.index(gas.model), 0,
                   len(GAS_MODELS) - 1)]
    for name, text in (("discharge_coefficient", "Discharge coefficient of the end gaps and the ring-liner "
                                                 "path (gas network)"),
                       ("land_clearance", "Radial clearance between the piston lands and the liner: land "
                                          "volumes and, times the end gap, the gap's flow area (gas network)")):
        lim = LIMITS[f"gas.{name}"]
        value = float(getattr(gas, name))
        unit = "1" if lim.unit == "-" else lim.unit
        v.append(parameter(f"gas.{name}", unit, text, value, lim.lo, lim.hi, default_display_unit(unit, value)))
    lim = LIMITS["ring.end_gap"]
    v += [parameter(f"ring[{k}].end_gap", "m", f"Ring {k}: closed end gap (gas network)", float(r.end_gap),
                    lim.lo, lim.hi, "mm") for k, r in enumerate(model.rings, start=1)]
    v += [_output(f"gas.{name}", name, "Real", unit, text) for name, unit, text in GAS_OUTPUTS]
    unit, text = GAS_LAND_OUTPUT
    v += [_output(f"gas.p_land[{k}]", "p_land", "Real", unit, text.replace("ring k + 1", f"ring {k + 1}")
                  .replace("ring k", f"ring {k}")) for k in range(1, model.n_rings)]
    return v


class RingPack(SupportSlave):
    """Piston ring pack of N rings sharing one liner oil film (FMI 2.0 co-simulation)."""

    author = "ringpack-twin"
    description = ("Piston ring-pack lubrication: N rings sharing one liner oil film, mixed "
                   "lubrication, mass-conserving cavitation, lubricator injection")
    rollback_failed_steps = False  # step() restores the solver itself when a sub-step fails

    def build_interface(self):
        note = cache_choice().note   # the kernel cache is not the configured one (read-only install)
        if note:
            self.log(note, Fmi2Status.warning)
        self.bundled = load_model(os.path.join(self.resources, self.manifest["model_file"]))
        variables = ringpack_interface(self.bundled)
        vr = {var.name: i for i, var in enumerate(variables)}
        n = self.bundled.n_rings
        self._vr_in = tuple(vr[k] for k in ("crank_angle", "crank_speed", "p_cyl", "p_scav",
                                            "T_liner_top", "T_liner_bottom", "q_inj"))
        self._vr_land = tuple(vr[f"p_land[{k}]"] for k in range(1, n))
        self._overrides = {o.name: vr[o.name] for o in override_names(self.bundled)}
        self._vr_out = vr["ring[1].h_min"]
        self._vr_retries = vr["retries"]
        self._vr_gas = vr[f"gas.{GAS_OUTPUTS[0][0]}"]
        self._gas_parameters = {name: vr[name] for name in ("gas.model", "gas.discharge_coefficient",
                                                            "gas.land_clearance")}
        self._end_gaps = tuple(vr[f"ring[{k}].end_gap"] for k in range(1, n + 1))
        self._evaporation_parameters = {name: vr[name] for name in
                                        ["evaporation.model"] + [f"evaporation.{p}" for p, _ in EVAPORATION_PARAMETERS]}
        self._vr_oil = vr[OIL_OUTPUTS[0][0]]
        self._ring_fields = attrgetter(*(name for name, _, _ in RING_OUTPUTS))
        self._pack_fields = attrgetter(*(name for name, _, _ in PACK_OUTPUTS))
        first = self._vr_out
        self._casts = tuple((i - first, CASTS[var.type]) for i, var in enumerate(variables)
                            if i >= first and var.type in ("Integer", "Boolean"))
        self.sim = None
        self._where = None
        self._save_to = ""   # save_state, set at initialisation
        return variables

    def initialize(self, parameters, set_by_host):
        path = parameters["model_file"].strip()
        model = self.bundled if not path else load_model(path)
        if (model.n_rings, model.liner.n_samples) != (self.bundled.n_rings, self.bundled.liner.n_samples):
            raise ModelFileError(
                f"model_file {path}: {model.n_rings} rings and {model.liner.n_samples} liner samples, "
                f"but this RingPack.fmu was built for {self.bundled.n_rings} rings and "
                f"{self.bundled.liner.n_samples} samples (rebuild: twin build --model {path})")
        overrides = {}
        for name in set_by_host & self._overrides.keys():
            value = parameters[name]
            if value == self.variables[self._overrides[name]].start:
                continue  # the start value changes nothing (and does not override another model file)
            overrides[name] = float(value)
        if overrides:
            model = apply_overrides(model, overrides)
        if "land_pressure_from_inputs" in set_by_host:
            model = replace(model, gas=replace(model.gas, land_pressure_from_inputs=bool(
                parameters["land_pressure_from_inputs"])))
        model = self._with_gas_parameters(model, parameters, set_by_host)
        model = self._with_evaporation_parameters(model, parameters, set_by_host)
        self.model = model
        self.sim = PackSimulator(model)
        self.sim.reset(self.values[self._vr_in[0]])  # rings seated at the crank angle the host starts from
        warm = parameters["initial_state"].strip()
        if warm:
            try:
                self.sim.warm_start(read_bytes(warm, MAX_STATE_BYTES), self.values[self._vr_in[0]])
            except (OSError, ValueError) as exc:
                raise ModelFileError(f"initial_state {warm}: {exc}") from None
        self._save_to = parameters["save_state"].strip()
        self.max_step_angle = model.numerics.max_step_angle
        self.max_step_time = model.numerics.max_step_time
        self._write_outputs(self.sim.outputs())  # the initial state, before the first step
        self._write_gas()
        self._write_oil()

    def _with_gas_parameters(self, model, parameters, set_by_host):
        """The model with the gas parameters the host set (a start value changes nothing, as for the overrides)."""
        def given(name, vr):
            return name in set_by_host and parameters[name] != self.variables[vr].start

        changes = {}
        for name, vr in self._gas_parameters.items():
            if given(name, vr):
                key = name.split(".", 1)[1]
                changes[key] = GAS_MODELS[int(parameters[name])] if key == "model" else float(parameters[name])
        gaps = {k: float(parameters[f"ring[{k + 1}].end_gap"]) for k, vr in enumerate(self._end_gaps)
                if given(f"ring[{k + 1}].end_gap", vr)}
        try:
            if changes:
                model = replace(model, gas=replace(model.gas, **changes))
            if gaps:
                model = replace(model, rings=tuple(replace(r, end_gap=gaps.get(k, r.end_gap))
                                                   for k, r in enumerate(model.rings)))
        except ModelFileError as exc:
            raise ModelFileError(f"gas parameters: {exc}") from None
        return model

    def _with_evaporation_parameters(self, model, parameters, set_by_host):
        """The model with the evaporation parameters the host set (a start value changes nothing)."""
        changes = {}
        for name, vr in self._evaporation_parameters.items():
            if name in set_by_host and parameters[name] != self.variables[vr].start:
                key = name.split(".", 1)[1]
                changes[key] = EVAPORATION_MODELS[int(parameters[name])] if key == "model" else float(parameters[name])
        if not changes:
            return model
        try:
            return replace(model, evaporation=replace(model.evaporation, **changes))
        except ModelFileError as exc:
            raise ModelFileError(f"evaporation parameters: {exc}") from None

    def _write_oil(self):
        """The oil-sink outputs (OIL_OUTPUTS: the evaporated oil) into their variables."""
        vec = self.sim.oil_output_vector().tolist()
        self.values[self._vr_oil:self._vr_oil + len(vec)] = vec

    def _write_gas(self):
        """The gas outputs (gas network, or the land pressures the rings saw) into their variables."""
        vec = self.sim.gas_output_vector().tolist()
        self.values[self._vr_gas:self._vr_gas + len(vec)] = vec

    def terminate(self):
        """Write the state to ``save_state`` (atomically: a temporary file renamed), then terminate."""
        path = self._save_to
        if path and self.sim is not None:
            tmp = f"{path}.tmp{os.getpid()}"
            try:
                os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
                with open(tmp, "wb") as fh:
                    fh.write(self.sim.serialize())
                os.replace(tmp, path)
                self.log(f"ring-pack state saved to {path}")
            except OSError as exc:
                self.log(f"save_state {path}: not written ({exc})", Fmi2Status.error)
                if os.path.exists(tmp):
                    os.unlink(tmp)
        super().terminate()

    def step(self, current_time, step_size):
        v = self.values
        theta, omega, p_cyl, p_scav, t_top, t_bottom, q_inj = (v[i] for i in self._vr_in)
        p_land = tuple(v[i] for i in self._vr_land)
        grid = grid_substeps(theta, omega, step_size, self.max_step_angle, self.max_step_time)
        n = substep_count(omega, step_size, self.max_step_angle, self.max_step_time) if grid is None else len(grid[0])
        sim = self.sim
        retries, jumps = v[self._vr_retries], sim.jump_steps
        try:
            # every sub-step in one compiled call; a failure leaves the solver as it was
            sim.advance_substeps(PackInputs(theta, omega, p_cyl, p_scav, t_top, t_bottom, q_inj, p_land),
                                 step_size, n, grid)
        except BaseException:
            k = max(sim.failed_row, 0)
            angles, dt = substep_angles(theta, omega, step_size, n) if grid is None else (grid[0], grid[1][0])
            self._where = (current_time + k * dt, angles[k], k, n)
            raise
        self._write_vector(sim.output_vector())
        self._write_gas()
        self._write_oil()
        if v[self._vr_retries] != retries:
            self.log(f"doStep at t = {current_time:.9g} s (crank angle {math.degrees(theta):.4f} deg): "
                     f"{v[self._vr_retries] - retries:.0f} sub-step(s) needed the solver's retries (smaller "
                     f"sub-steps, then a relaxed force tolerance); solved", Fmi2Status.warning)
        if sim.jump_steps != jumps:
            self.log(f"doStep at t = {current_time:.9g} s (crank angle {math.degrees(theta):.4f} deg): "
                     f"{sim.jump_steps - jumps} sub-step(s) found no force balance (the film load jumps across the "
                     f"applied load): the ring is held at the jump with the load unbalanced there",
                     Fmi2Status.warning)

    def _write_vector(self, vec):
        """Copy the solver's output vector (rings, pack, liner films: value-reference order) into the outputs."""
        out = vec.tolist()
        i, m = self._vr_out, self.sim.n_liner_samples
        k = len(out) - m
        v = self.values
        v[i:i + k] = out[:k]
        v[i + k + m:i + k + 2 * m] = out[k:]   # liner.h (liner.y, fixed, lies between)
        for offset, cast in self._casts:   # counters and flags: whole-valued floats -> Integer, Boolean
            v[i + offset] = cast(v[i + offset])

    def _write_outputs(self, out):
        """Copy a PackOutputs into the output variables (value-reference order)."""
        v = self.values
        i = self._vr_out
        for ring in out.rings:
            fields = self._ring_fields(ring)
            v[i:i + len(fields)] = fields
            i += len(fields)
        fields = self._pack_fields(out)
        v[i:i + len(fields)] = fields
        i += len(fields)
        m = len(out.liner_h)
        v[i:i + m] = out.liner_y.tolist()
        v[i + m:i + 2 * m] = out.liner_h.tolist()
        first = self._vr_out
        for offset, cast in self._casts:   # counters and flags: whole-valued floats -> Integer, Boolean
            v[first + offset] = cast(v[first + offset])

    def failure_context(self):
        if self._where is None:
            angle = self.values[self._vr_in[0]]
            return f" [crank angle input {angle:.9g} rad = {math.degrees(angle):.4f} deg]"
        t, angle, k, n = self._where
        self._where = None
        return (f" [at t = {t:.9g} s, crank angle {angle:.9g} rad = {math.degrees(angle):.4f} deg, "
                f"sub-step {k + 1} of {n}]")
