"""A pack of N rings sharing one liner oil film: the time-stepping simulator.

Each step (physics.md §6, §10, §11):

1. check the inputs (finite, pressures >= 0, temperature in range, crank angle
   not jumping backwards against the direction of rotation);
2. advance the crank ``θ1 = θ0 + ω dt``; ring edges at ``y(θ1) + z_k``;
3. at a reversal of the sliding direction, book the oil accumulated in front
   of each ring by destination: top ring at TDC → consumed, bottom ring at BDC
   → drained, other rings → deposited on the liner just outside the former
   leading edge (``thesis_mode``: lost, booked as consumed at TDC and drained
   at BDC);
4. inject the lubricator volume ``q_inj dt`` as a triangle at the quill;
5. process the rings in the order they meet the oil (top ring first when
   oil enters at the top edges, i.e. on the upstroke): the leading edge takes
   up the liner oil it sweeps, the ring solves its force balance with
   flooded/starved mass conservation (:func:`ringpack.packstep.ring_loop`), the
   trailing edge leaves its outlet film on the band it swept;
6. with ``[evaporation] model = "lumped"``, the liner film above the top ring
   loses what evaporates into the cylinder gas (:mod:`ringpack.evaporation`).

Every volume moves between named stores, so the budget
``initial + injected = liner + accumulated + under rings + consumed + drained + evaporated``
closes to rounding at every step. A step that fails (bad input,
:class:`~ringpack.errors.ConvergenceError`) changes nothing: the state is
committed only when every ring has converged.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from . import gasnetwork as gn
from .facechannel import SEALING_LENGTH, face_conductance
from . import packloop as pl
from .errors import ConvergenceError, InputError, check_finite
from .gas import inter_ring_pressures, pressures_from_inputs
from .kinematics import piston_position
from .liner import liner_grid, remove_band
from .masscons import N_WORK as _MC_WORK, full_content
from .outputs import GAS_OUTPUTS, OIL_OUTPUTS, PACK_OUTPUTS, PackInputs, PackOutputs, RingOutputs
from .packloop import advance_rows, oil_outputs, output_vector, pack_outputs, split_fraction
from .packstep import N_HIST, RingSet, Work
from .reynolds import JUMP_OK
from .ring import REGIME_COLLAPSED, RingKernel, film_volume
from .flowfactors import expected_gap
from .viscosity import Lubricant

_BACKWARD_TOL = 1e-3  # rad: tolerated crank-angle mismatch against the direction of rotation
_RETRY_SUBSTEPS = (2, 4, 8)  # sub-steps of a failed step's retries, in this order
_RELAXED_RTOL = 1e-6  # the last retry's force tolerance (the stall tolerance of the force balance)
# a collapsed ring (ringpack.ring) is its collapse valve's in the gas network, not an open face (RingOutputs column)
_REGIME = RingOutputs._fields.index("regime")
# a ring whose film has no wetted length opens its face to the gas (ringpack.facechannel)
_H_MIN, _X_IN, _X_CAV = (RingOutputs._fields.index(k) for k in ("h_min", "x_inlet", "x_cav"))


def dead_centre_split(theta0: float, dtheta: float) -> float | None:
    """Fraction of the step [θ0, θ0 + Δθ] at which it crosses a dead centre θ = kπ, or None.

    Crosshead kinematics without offset: the piston velocity vanishes exactly
    at θ = kπ (TDC for even k, BDC for odd k), ahead (Δθ > 0) or astern
    (Δθ < 0). A dead centre within 1 % of either end of the step is
    not split off: that sliver (duration below 1 % of the step, where the
    sliding speed is below 1 % of the step's) goes with its neighbour, so no
    step is cut into a part of vanishing length. (The compiled step calls
    :func:`ringpack.packloop.split_fraction`, of which this is the Python face.)
    """
    frac = split_fraction(float(theta0), float(dtheta))
    return None if frac < 0.0 else frac


#: How far from the start angle, within a revolution, a saved state may stand (:meth:`PackSimulator.warm_start`). [rad]
WARM_START_TOLERANCE = math.radians(2.0)


@dataclass(frozen=True)
class PackState:
    """Everything that persists between steps (copied on get/set).

    Volumes per unit circumference [m³/m]; films [m]; angles [rad]; time [s].
    The rings are evaluated once per step, at its midpoint: ``h0`` is the film
    of the last evaluation and ``h0_old`` the one before (the squeeze history),
    ``h0_older`` the one before that and ``a_older`` the starved inlet then
    (with ``a_frac``, ``a_prev``: the Newton's quadratic start), ``eval_lag``
    the time from the last evaluation to the end of the last step and
    ``eval_gap`` the time between the last two evaluations (0: none yet).
    ``v_short`` what the films' solutions hold beyond the oil booked under
    the rings, summed over the rings at the last step (a diagnostic, physics.md
    "The oil under the rings"). ``content`` (n rings × nx face nodes, ring
    frame) the oil under each ring node by node with the mass-conserving film
    (``[numerics] film = "mass_conserving"``, :mod:`ringpack.masscons`; its rows
    sum to ``v_under``), else empty (n × 0); ``content_history`` (n × (nx + 3))
    what its BDF2 step needs: the content one step before and the last step's
    oil in, length and direction (:func:`ringpack.packstep.ring_loop_mc`).
    ``v_evaporated`` the oil the
    liner film has lost to the cylinder gas (``[evaporation] model``,
    :mod:`ringpack.evaporation`; 0 when off).
    """

    step: int
    time: float
    crank_angle: float
    direction: float
    started: bool
    h0: np.ndarray
    h0_old: np.ndarray
    eval_lag: float
    eval_gap: float
    v_acc: np.ndarray
    v_under: np.ndarray
    v_passed: np.ndarray
    a_frac: np.ndarray
    a_prev: np.ndarray
    h_flood: np.ndarray
    deposit: np.ndarray
    y_top: np.ndarray
    h0_older: np.ndarray
    a_older: np.ndarray
    liner_h: np.ndarray
    v_consumed: float
    v_drained: float
    v_injected: float
    v_supplied: float
    v_initial: float
    e_fric: float
    retries: int
    last_ring_outputs: tuple
    v_short: float = 0.0
    v_evaporated: float = 0.0
    gas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    content: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    content_history: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def copy(self) -> "PackState":
        """Deep copy (arrays copied)."""
        return replace(self, **{f.name: getattr(self, f.name).copy() for f in fields(self)
                                if isinstance(getattr(self, f.name), np.ndarray)})


def _history_misfits(history, n_rings: int, columns: int) -> bool:
    """Whether a state's ``content_history`` cannot be this simulator's: absent or empty is accepted (the
    next step of the film that carries its content is then backward Euler's), any other shape is not."""
    return history is not None and np.size(history) > 0 and np.shape(history) != (n_rings, columns)


class PackSimulator:
    """Time-stepping ring-pack simulator; see the module docstring for one step.

    The state lives in three preallocated buffers (:mod:`ringpack.packloop`):
    :meth:`advance` and :meth:`advance_substeps` make one compiled call per call,
    :meth:`get_state`/:meth:`set_state` convert it to and from a :class:`PackState`.

    Parameters
    ----------
    model : ringpack.model.PackModel
    """

    def __init__(self, model):
        self.model = model
        g = model.geometry
        self._R, self._L, self._D = g.crank_radius, g.rod_length, g.bore
        self._circ = math.pi * g.bore
        self._lube = Lubricant(model.oil.nu40, model.oil.nu100, model.oil.density, model.oil.eta_fixed)
        self._kernels = [RingKernel(r, model) for r in model.rings]
        self._stack_kernels()
        self._widths = np.array([r.width for r in model.rings])
        self._offsets = np.array([r.offset for r in model.rings])
        self._p_spring = np.array([r.p_spring for r in model.rings])
        self._drops = tuple(r.pressure_drop for r in model.rings[:-1])
        self._network = model.gas.model == "network"
        self._gas_geo = gn.network_geometry(model)
        self._gas = gn.fresh_state(len(model.rings), model.gas.p_scav)
        stroke = g.stroke
        y_top = self._offsets[0]
        y_bot = stroke + self._offsets[-1] + self._widths[-1]
        margin = max(model.quill.width, 8 * model.liner.cell_size, 0.01 * stroke)
        # every ring edge's positions at the dead centres are cell edges, with graded cells around them
        # (ringpack.liner; physics.md, "The liner cells at the dead centres")
        turns = (piston_position(0.0, self._R, self._L), piston_position(math.pi, self._R, self._L))
        refine = ([x + e for x in turns for o, w in zip(self._offsets, self._widths) for e in (o, o + w)]
                  if model.liner.dead_centre_cells else [])
        self.grid = liner_grid(y_top, y_bot, model.liner.cell_size, margin, refine)
        self._cell_lengths = np.ascontiguousarray(self.grid.lengths)
        self.quill_height = y_top + model.quill.position * stroke
        m = model.liner.n_samples
        self.liner_sample_heights = y_top + (np.arange(m) + 0.5) * (y_bot - y_top) / m
        self._sample_cells = self.grid.cells_of(self.liner_sample_heights).astype(np.int64)
        self.n_rings = len(model.rings)
        self.n_liner_samples = m
        n = self.n_rings
        self._geo = np.zeros(pl.N_GEO + self.grid.n + 1)
        self._geo[[pl.G_R, pl.G_L, pl.G_CIRC, pl.G_STROKE, pl.G_QUILL_Y, pl.G_QUILL_W]] = (
            self._R, self._L, self._circ, stroke, self.quill_height, model.quill.width)
        self._geo[pl.G_EDGES:] = self.grid.edges
        self._geo[pl.G_THESIS] = 1.0 if model.numerics.thesis_mode else 0.0
        self._geo[pl.G_FLOODED] = 1.0 if self._flooded else 0.0
        self._mass_conserving = model.numerics.film != "reynolds"
        # per ring: the content (nx), the content a step before (nx) and the step's history: packstep.H_*
        self._content_nx = model.numerics.nx if self._mass_conserving else 0
        self._content_nodes = 2 * self._content_nx + N_HIST if self._mass_conserving else 0
        # 0: the quasi-steady film; 1: the film that carries its content, backward Euler; 2: the same, BDF2
        self._geo[pl.G_MASSCONS] = ({"mass_conserving": 2.0, "mass_conserving_euler": 1.0}
                                    .get(model.numerics.film, 0.0))
        ev = model.evaporation
        self._geo[[pl.G_EVAP, pl.G_KG, pl.G_MOLAR, pl.G_TB, pl.G_DH]] = (
            1.0 if ev.on else 0.0, ev.mass_transfer_coefficient, ev.molar_mass, ev.boiling_point, ev.enthalpy)
        self._bufs = np.zeros((3, pl.buffer_size(n, self.grid.n, self._content_nodes)))
        self._cur = 0
        self._info = np.zeros(pl.N_INFO)
        # the compiled step's named containers (ringpack.packstep): the rings, and the work arrays
        self._rings = RingSet(self._offsets, self._widths, self._xh0s, self._p_spring, self._pars, self._tx2d,
                              self._tf2d, self._ntab, self._faces, self._cums)
        # (the state before a part whose starved/fed change is being located, and the flags before it)
        self._work = Work(self._ress, self._wss, self._outs, self._info, np.zeros(self._bufs.shape[1]),
                          np.zeros(n))
        self._no_record = np.zeros((0, 0))
        self._n_out = n * pl.N_RING_OUT + pl.N_PACK_OUT + m
        self._out_vec = np.zeros(self._n_out)
        self.failed_row = -1   # the step row (sub-step) of the last failure, for the FMU's message
        self.jump_steps = 0    # steps solved by the last fallback (a ring held at a jump of its film load)
        self._cp = None
        self.reset()

    def _stack_kernels(self) -> None:
        """Per-ring kernel arrays stacked for :func:`ringpack.packstep.ring_loop` (its ``RingSet``)."""
        ks = self._kernels
        self._pars = np.stack([k.par for k in ks])
        ntab = np.array([k.tx.size for k in ks], dtype=np.int64)
        self._ntab = ntab
        self._tx2d = np.zeros((len(ks), ntab.max()))
        self._tf2d = np.zeros((len(ks), ntab.max()))
        for i, k in enumerate(ks):
            self._tx2d[i, :k.tx.size] = k.tx
            self._tf2d[i, :k.tf.size] = k.tf
        self._faces = np.stack([k.face for k in ks])
        self._cums = np.stack([k.cum for k in ks])
        self._ress = np.stack([k.res for k in ks])
        self._outs = np.stack([k.out for k in ks])
        # work arrays of the mass-conserving film (ringpack.masscons), one per ring
        self._wss = np.zeros((len(ks), _MC_WORK, self.model.numerics.nx))
        self._xh0s = np.array([k.xh0 for k in ks])
        num = self.model.numerics
        # in the order of the indices packloop.U_*
        self._numerics = np.array([num.force_rtol, num.max_iterations, num.dead_centre_window,
                                   num.dead_centre_step, num.reversal_window, num.reversal_step,
                                   num.reversal_step_ratio, num.switch_step], dtype=float)
        oil = self.model.oil
        self._visc = np.array([oil.eta_fixed, self._lube.C1, self._lube.C2, oil.density])
        self._flooded = self.model.liner.supply == "flooded"

    # ---------------------------------------------------------------- state
    def reset(self, crank_angle: float = 0.0) -> None:
        """Back to the initial state with the piston at ``crank_angle`` [rad].

        The liner carries the flat initial film ``h_initial`` except under the
        rings (and, with the evaporation on, above the top ring's upper edge at
        TDC, which no ring passes): each ring starts with a full film of minimum ``h0`` (at least
        the initial film and 3σ) as its own store, and the liner cells under
        its footprint are emptied over the part the ring covers, so every
        volume is counted once (physics.md §6, initial state). A first step
        that starts at another angle seats the rings there instead.
        """
        mdl = self.model
        crank_angle = check_finite("crank_angle", crank_angle, "rad")
        h_init = mdl.liner.h_initial
        h0 = np.full(self.n_rings, max(h_init, 3.0 * mdl.surface.sigma, 1e-6))
        if self._mass_conserving:
            # every ring's content a full film: the store is the sum of its nodes
            content = np.array([full_content(k, h) for k, h in zip(self._kernels, h0)])
            v_under = content.sum(axis=1)
            history = np.hstack([content, np.zeros((self.n_rings, N_HIST))])   # no step yet: the first is Euler's
        else:
            content = np.zeros((self.n_rings, 0))
            history = np.zeros((self.n_rings, 0))
            v_under = np.array([film_volume(k, h) for k, h in zip(self._kernels, h0)])
        liner = np.full(self.grid.n, h_init)
        if mdl.evaporation.on:
            # no ring ever passes the liner cells wholly above the top ring's upper edge at TDC: there the
            # start-up film would only evaporate (173 mm3 on the 4T50ME-X, over hundreds of revolutions), so
            # they start dry; the cell holding the edge keeps its film, so that the oil at the start does not
            # depend on where the rings are seated (that cell's average also gives the footprint's oil)
            liner[:int(self.grid.cells_of(self._offsets[0]))] = 0.0
        y_top = self._offsets + piston_position(crank_angle, self._R, self._L)
        for top, width in zip(y_top, self._widths):
            remove_band(liner, self.grid.edges, top, top + width)
        v0 = self.grid.volume(liner) + float(v_under.sum())
        n = self.n_rings
        self._load(PackState(0, 0.0, crank_angle, 1.0, False, h0, h0.copy(), 0.0, 0.0, np.zeros(n), v_under,
                             np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((2, n)), np.zeros((2, n)), y_top,
                             np.zeros(n), np.zeros(n),
                             liner, 0.0, 0.0, 0.0, 0.0, v0, 0.0, 0, (), v_short=0.0, v_evaporated=0.0,
                             gas=gn.fresh_state(n, mdl.gas.p_scav), content=content, content_history=history))

    def _load(self, state: PackState) -> None:
        """Write ``state`` into the committed buffer (copied)."""
        buf = self._bufs[self._cur]
        n = self.n_rings
        for i, name in enumerate(pl.SCALARS[:pl.N_STATE_SCALARS]):
            buf[i] = float(getattr(state, name))
        buf[pl.S_NCONT] = self._content_nodes
        for (name, rows), start in zip(pl.RING_ROWS, self._row_starts()):
            buf[start:start + rows * n] = np.ravel(getattr(state, name))
        ring_out = self._ring_out(buf)
        if state.last_ring_outputs:
            ring_out[:] = np.array(state.last_ring_outputs, dtype=float).reshape(ring_out.shape)
            buf[pl.S_HASOUT] = 1.0
        else:
            ring_out[:] = 0.0
            buf[pl.S_HASOUT] = 0.0
        liner, content = self._liner_content(buf)
        liner[:] = state.liner_h
        if self._content_nodes:
            nx = state.content.shape[1]
            content[:, :nx] = state.content
            hist = getattr(state, "content_history", None)   # (a state pickled before it was kept: None)
            # a state without the history (forged, or from before it was kept): the next step is Euler's
            content[:, nx:] = (hist if np.shape(hist) == (n, self._content_nodes - nx)
                               else np.hstack([state.content, np.zeros((n, N_HIST))]))
        size = gn.state_size(n)
        self._gas = (np.array(state.gas, dtype=float) if np.size(state.gas) == size   # (a forged state may lack it)
                     else gn.fresh_state(n, self.model.gas.p_scav))
        self._cp = None

    def _ring_out(self, buf):
        """View of the ring outputs of the last internal step in a state buffer, (n, N_RING_OUT)."""
        n = self.n_rings
        return buf[pl.NS + pl.N_RING_ROWS * n:pl.NS + (pl.N_RING_ROWS + pl.N_RING_OUT) * n].reshape((n, pl.N_RING_OUT))

    def _liner_content(self, buf):
        """Views of the liner cells and the films' content (n, content_nodes) in a state buffer."""
        n = self.n_rings
        start = pl.NS + (pl.N_RING_ROWS + pl.N_RING_OUT) * n
        end = start + self.grid.n
        return buf[start:end], buf[end:].reshape((n, self._content_nodes))

    def _row_starts(self):
        n = self.n_rings
        start = pl.NS
        for _, rows in pl.RING_ROWS:
            yield start
            start += rows * n

    def get_state(self) -> PackState:
        """A deep copy of the current state."""
        buf = self._bufs[self._cur]
        n = self.n_rings
        values = {name: float(buf[i]) for i, name in enumerate(pl.SCALARS[:pl.N_STATE_SCALARS])}
        values["step"] = int(values["step"])
        values["retries"] = int(values["retries"])
        values["started"] = bool(values["started"])
        for (name, rows), start in zip(pl.RING_ROWS, self._row_starts()):
            a = buf[start:start + rows * n].copy()
            values[name] = a.reshape((2, n)) if rows == 2 else a
        values["last_ring_outputs"] = (tuple(RingOutputs(*r) for r in self._ring_out(buf).tolist())
                                       if buf[pl.S_HASOUT] > 0.5 else ())
        liner, content = self._liner_content(buf)
        values["liner_h"] = liner.copy()
        nx = self._content_nx
        values["content"] = content[:, :nx].copy()
        values["content_history"] = content[:, nx:].copy()
        values["gas"] = self._gas.copy()
        return PackState(**values)

    @property
    def _state(self) -> PackState:
        """The current state (a copy; assigning loads one unchecked, as a test forging a state does)."""
        return self.get_state()

    @_state.setter
    def _state(self, state: PackState) -> None:
        self._load(state)

    def set_state(self, state: PackState) -> None:
        """Restore a state obtained from :meth:`get_state` (copied)."""
        if (state.h0.shape != (self.n_rings,) or state.liner_h.shape != (self.grid.n,)
                or state.content.shape != (self.n_rings, self._content_nx)
                or _history_misfits(getattr(state, "content_history", None), self.n_rings,
                                    self._content_nodes - state.content.shape[1])
                or np.shape(state.gas) != (gn.state_size(self.n_rings),)):
            raise InputError("state does not belong to this model (ring count, liner grid, film model or gas state "
                             "differs)")
        gn.check_state(np.asarray(state.gas, dtype=float))
        self._load(state)

    def checkpoint(self) -> "Checkpoint":
        """A rollback point for :meth:`restore` (a copy of the state, made once per state).

        Calling it again before the state changes returns the same object.
        """
        if self._cp is None:
            self._cp = Checkpoint(self.get_state())
        return self._cp

    def restore(self, checkpoint: "Checkpoint") -> None:
        """Go back to a :meth:`checkpoint` of this simulator."""
        self._load(checkpoint.state)
        self._cp = checkpoint

    def serialize(self) -> bytes:
        """The state as plain data (JSON header + raw arrays, :mod:`ringpack.state_codec`)."""
        from .state_codec import state_to_bytes

        return state_to_bytes(self.get_state())

    def deserialize(self, data: bytes) -> None:
        """Restore a state written by :meth:`serialize`, checked against this simulator's state.

        Raises
        ------
        ringpack.state_codec.StateFormatError
            (an :class:`InputError`) naming what does not match; the state is then unchanged.
        """
        self.set_state(self._decoded(data))

    def _decoded(self, data: bytes) -> PackState:
        """A state from :meth:`serialize`'s bytes, its gas network's too checked (StateFormatError)."""
        from .state_codec import StateFormatError, state_from_bytes

        state = state_from_bytes(data, self.get_state())
        try:
            gn.check_state(state.gas)
        except InputError as exc:
            raise StateFormatError(f"serialized solver state: {exc}") from None
        return state

    def warm_start(self, data: bytes, crank_angle: float) -> None:
        """Start a new run from a saved state (:meth:`serialize` of a run-in) at ``crank_angle`` [rad].

        The films, the liner, the banks and the stores under the rings are the
        saved ones; the run's counters start again (consumed, drained, injected,
        supplied, evaporated, friction energy, retries, step, time: 0), the oil in the model
        becomes the run's initial oil (so the budget closes from here), and the
        crank angle is the new start's. A run-in of whole revolutions at a
        constant load reaches a periodic state (physics.md, "The oil under the
        rings": 43 revolutions at 75 % load, 47 at 50 %), so the new run's
        per-cycle figures are not a transient of the start-up film; save it after
        a whole number of feed periods (the lubricator's injections every n
        revolutions) so that the feed's phase matches.

        Raises
        ------
        ringpack.state_codec.StateFormatError
            Not a state of this simulator (another model: ring count, liner grid).
        InputError
            The saved state stands at another point of the revolution than ``crank_angle``.
        """
        crank_angle = check_finite("crank_angle", crank_angle, "rad")
        s = self._decoded(data)
        offset = math.remainder(s.crank_angle - crank_angle, 2.0 * math.pi)
        if abs(offset) > WARM_START_TOLERANCE:
            raise InputError(f"the saved state stands at {math.degrees(s.crank_angle) % 360.0:.4f} deg of the "
                             f"revolution, the run starts at {math.degrees(crank_angle) % 360.0:.4f} deg (at "
                             f"most {math.degrees(WARM_START_TOLERANCE):g} deg apart): save it after whole "
                             "revolutions from the same angle")
        oil = self.grid.volume(s.liner_h) + float(s.v_acc.sum()) + float(s.v_under.sum())
        # the rings reseated at the new angle (a co-simulation ends within a step of a whole revolution:
        # 1 deg from TDC moves them 0.15 mm on the 4T50ME-X), the liner film where it was
        y_top = self._offsets + piston_position(crank_angle, self._R, self._L)
        self.set_state(replace(s, step=0, time=0.0, crank_angle=crank_angle, y_top=y_top, v_consumed=0.0,
                               v_drained=0.0, v_evaporated=0.0, v_injected=0.0, v_supplied=0.0, v_initial=oil,
                               e_fric=0.0, retries=0, gas=gn.restarted(s.gas, crank_angle)))

    # ---------------------------------------------------------------- step
    def _check(self, inputs: PackInputs, dt: float, started: bool, previous_angle: float):
        """Checked inputs of one step: (dt, θ, ω, q_inj, p_above, p_below); ``previous_angle`` for the jump test."""
        dt = check_finite("dt", dt, "s")
        if dt <= 0.0:
            raise InputError(f"dt = {dt!r} s must be > 0")
        theta = check_finite("crank_angle", inputs.crank_angle, "rad")
        omega = check_finite("crank_speed", inputs.crank_speed, "rad/s")
        q_inj = check_finite("q_inj", inputs.q_inj, "m3/s")
        if q_inj < 0.0:
            raise InputError(f"q_inj = {q_inj!r} m3/s must be >= 0")
        for name in ("T_liner_top", "T_liner_bottom"):
            t = check_finite(name, getattr(inputs, name), "K")
            if not 200.0 <= t <= 800.0:
                raise InputError(f"{name} = {t!r} K is outside the allowed range [200, 800] K")
        if started:
            jump = theta - previous_angle
            sense = math.copysign(1.0, omega) if omega != 0.0 else 0.0
            if (sense != 0.0 and jump * sense < -_BACKWARD_TOL) or (sense == 0.0 and abs(jump) > _BACKWARD_TOL):
                raise InputError(
                    f"crank_angle jumps backwards: {theta!r} rad after {previous_angle!r} rad at crank_speed "
                    f"{omega!r} rad/s (running {'astern' if omega < 0 else 'ahead' if omega > 0 else 'stopped'})")
        if self.model.gas.land_pressure_from_inputs and self.n_rings > 1:
            p_above, p_below = pressures_from_inputs(inputs.p_cyl, inputs.p_scav, inputs.p_land or ())
        else:
            p_above, p_below = inter_ring_pressures(inputs.p_cyl, inputs.p_scav, self._drops)
        return dt, theta, omega, q_inj, p_above, p_below

    def _rows(self, inputs: PackInputs, step_size: float, n: int = 1) -> np.ndarray:
        """The step table of :func:`ringpack.packloop.advance_rows`: ``n`` steps of ``step_size / n``, inputs held.

        Row k starts at ``θ + k (ω step_size / n)`` (from the integer k, the rule
        of :func:`fmi_support.substep.substep_angles`). Seats the rings at θ when
        the first step starts elsewhere than the simulator was reset at.
        """
        buf = self._bufs[self._cur]
        started = buf[pl.S_STARTED] > 0.5
        dt = step_size / n if n > 1 else step_size
        dt, theta0, omega, q_inj, p_above, p_below = self._check(inputs, dt, started, float(buf[pl.S_ANGLE]))
        if not started and abs(theta0 - buf[pl.S_ANGLE]) > _BACKWARD_TOL:
            self.reset(theta0)  # the first step starts elsewhere: seat the rings there
        nr = self.n_rings
        rows = np.empty((n, pl.N_ROW_FIXED + 2 * nr))
        rows[:, pl.C_THETA] = theta0 + np.arange(n) * (omega * step_size / n) if n > 1 else theta0
        rows[:, pl.C_OMEGA] = omega
        rows[:, pl.C_DT] = dt
        rows[:, pl.C_TTOP] = inputs.T_liner_top
        rows[:, pl.C_TBOT] = inputs.T_liner_bottom
        rows[:, pl.C_QINJ] = q_inj
        rows[:, pl.N_ROW_FIXED:pl.N_ROW_FIXED + nr] = p_above
        rows[:, pl.N_ROW_FIXED + nr:] = p_below
        return rows

    def step_table(self, inputs: list, dt: float) -> np.ndarray:
        """The step table of a run of steps of ``dt`` [s], one per :class:`PackInputs` (each checked as
        :meth:`advance` checks it, against the end of the step before), for :meth:`run_rows`."""
        rows = np.empty((len(inputs), pl.N_ROW_FIXED + 2 * self.n_rings))
        if not inputs:
            return rows
        rows[0] = self._rows(inputs[0], dt)[0]
        previous = rows[0, pl.C_THETA] + rows[0, pl.C_OMEGA] * dt
        nr = self.n_rings
        for i in range(1, len(inputs)):
            dt_i, theta, omega, q_inj, p_above, p_below = self._check(inputs[i], dt, True, previous)
            r = rows[i]
            r[:pl.N_ROW_FIXED] = (theta, omega, dt_i, inputs[i].T_liner_top, inputs[i].T_liner_bottom, q_inj)
            r[pl.N_ROW_FIXED:pl.N_ROW_FIXED + nr] = p_above
            r[pl.N_ROW_FIXED + nr:] = p_below
            previous = theta + omega * dt_i
        return rows

    def step(self, inputs: PackInputs, dt: float) -> PackOutputs:
        """Advance one step of ``dt`` [s] with ``inputs`` held over it; outputs at its end."""
        self.advance(inputs, dt)
        return self.outputs()

    def advance(self, inputs: PackInputs, dt: float) -> None:
        """:meth:`step` without building the pack outputs.

        The rings are solved at the step's midpoint ``θ0 + ω dt/2`` (sliding
        speed, ring position for the liner temperature), the bands their edges
        sweep run from ``θ0`` to ``θ1 = θ0 + ω dt``, the volumes moved are the
        midpoint fluxes times ``dt``: the transport is second order in the step
        (physics.md §6, time integration). Ring outputs therefore hold at the
        midpoint of the step, the pack's volumes at its end.

        A step that contains a dead centre (θ = kπ) is solved as two parts split
        there (:func:`dead_centre_split`), so the sliding direction is constant
        within every part, the oil accumulated in front is booked at the dead
        centre itself, and the result is continuous in the step's end points
        (a host whose clock lands an ulp either side of a dead centre gets the
        same answer).

        A step whose force balance fails is solved again as 2, 4, then 8 equal
        sub-steps, and last as 8 accepting the stall tolerance with four times
        the iteration cap (``retries`` counts such steps); a failure after that
        raises :class:`ConvergenceError` and changes nothing.
        """
        self.run_rows(self._rows(inputs, dt))

    def advance_substeps(self, inputs: PackInputs, step_size: float, n: int, grid=None) -> None:
        """A communication step of ``step_size`` [s] as ``n`` equal sub-steps, inputs held: one compiled call.

        Sub-step k starts at ``θ + k ω h/n`` (:func:`fmi_support.substep.substep_angles`'s
        rule) and is :meth:`advance` in every respect (dead centres, retries). A
        failure of any sub-step leaves the state as it was before the call;
        :attr:`failed_row` then names the sub-step (0-based). ``grid`` = (start
        angles [rad], durations [s]) of the n sub-steps replaces the equal ones
        (:func:`fmi_support.substep.grid_substeps`: anchored to the crank angle).
        """
        self.failed_row = 0
        rows = self._rows(inputs, step_size, n)
        if grid is not None:
            rows[:, pl.C_THETA], rows[:, pl.C_DT] = grid
        self.run_rows(rows)

    def run_rows(self, rows: np.ndarray, record: np.ndarray | None = None,
                 gas_record: np.ndarray | None = None) -> None:
        """Advance over every step of a step table (:func:`ringpack.packloop.advance_rows`), retrying failed steps.

        ``record`` (rows × :attr:`n_outputs`), if given, receives the outputs
        (:meth:`output_vector`'s order) after each step, ``gas_record`` (rows ×
        :attr:`n_gas_outputs`) the gas outputs (:meth:`gas_output_vector`). All or
        nothing: a step that still fails after its retries raises and restores
        the state the call started from.

        With ``[gas] model = "network"`` the table is solved a row at a time: the
        gas network (:func:`ringpack.gasnetwork.advance`) steps first, from the
        row's cylinder and scavenge pressures and the rings as the step before left
        them, and its land pressures replace the row's (the rings' back and face
        pressures); then the rings step.
        """
        if self._network:
            self._run_network(rows, record, gas_record)
            return
        self._run_rows(rows, record)
        if rows.shape[0]:   # the land pressures the rings saw, for the gas outputs
            lands = rows[:, pl.N_ROW_FIXED + self.n_rings:pl.N_ROW_FIXED + 2 * self.n_rings - 1]
            self._gas = gn.with_lands(self._gas, lands[-1])
            if gas_record is not None:
                gas_record[:, :len(GAS_OUTPUTS)] = 0.0
                gas_record[:, len(GAS_OUTPUTS):] = lands

    def _run_network(self, rows: np.ndarray, record, gas_record) -> None:
        """:meth:`run_rows` with the gas network, row by row, all or nothing."""
        nr = self.n_rings
        f = pl.N_ROW_FIXED
        lands, aboves = slice(f + nr, f + 2 * nr - 1), slice(f + 1, f + nr)
        start_cur, saved, gas0 = self._cur, self._bufs[self._cur].copy(), self._gas
        gas, geo, j = self._gas, self._gas_geo, 0
        try:
            for j in range(rows.shape[0]):
                row = rows[j:j + 1].copy()
                r = row[0]
                if gas[gn.READY] < 0.5:   # the first step: the lands start at the row's (pressure-drop) pressures
                    gas = gn.started(gas, geo, r[lands], r[pl.C_THETA], r[pl.C_TTOP], r[pl.C_TBOT])
                gas = gn.advance(gas, geo, r[f], r[f + 2 * nr - 1], r[pl.C_TTOP], r[pl.C_TBOT], r[pl.C_THETA],
                                 r[pl.C_OMEGA], r[pl.C_DT], (0.0,) * nr, self._face_conductances())
                r[lands] = r[aboves] = gn.land_pressures(gas)
                self._run_rows(row, None if record is None else record[j:j + 1])
                self._gas = gas
                if gas_record is not None:
                    gn.output_vector(gas, gas_record[j])
        except BaseException:
            self._bufs[start_cur] = saved
            self._cur = start_cur
            self._gas = gas0
            self.failed_row = j
            raise

    def _face_conductances(self) -> list:
        """Per ring, the conductance of a face no film sealed in the last step, an empty film's
        (:mod:`ringpack.facechannel`; else 0) [m³]: the gas path past a face besides its end gap and
        its collapse valve (:mod:`ringpack.gasnetwork`; a ring its film lifts to the groove clearance
        stands on that film, which seals it)."""
        buf = self._bufs[self._cur]
        conductances = [0.0] * self.n_rings
        if buf[pl.S_HASOUT] < 0.5:
            return conductances
        sigma = self.model.surface.sigma
        for k, (ring, o) in enumerate(zip(self.model.rings, self._ring_out(buf))):
            if o[_REGIME] != REGIME_COLLAPSED and abs(o[_X_CAV] - o[_X_IN]) <= SEALING_LENGTH:
                conductances[k] = face_conductance(ring.profile, float(o[_H_MIN]), sigma, self._gas_geo.perimeter)
        return conductances

    def _run_rows(self, rows: np.ndarray, record: np.ndarray | None = None) -> None:
        """:meth:`run_rows` over the table as given (its gas pressures), in one compiled call and its retries."""
        rec = self._no_record if record is None else record
        start_cur = self._cur
        saved = None
        cur, j0, n_rows = self._cur, 0, rows.shape[0]
        while True:
            done = self._call(cur, rows[j0:], 1, self._numerics, rec[j0:] if rec.shape[0] else rec)
            if done >= 0:
                self._commit(done)
                return
            info = self._info
            j = j0 + int(info[pl.I_ROW])
            after = int(info[pl.I_BUFFER])
            failure = ConvergenceError("ring force balance did not converge", ring=int(info[pl.I_RING]) + 1,
                                       crank_angle=info[pl.I_ANGLE], residual=info[pl.I_RESIDUAL],
                                       iterations=int(info[pl.I_ITER]))
            if saved is None and after != start_cur:
                saved = self._bufs[start_cur].copy()   # the retries below may write over the call's start
            done = self._retry(after, rows[j:j + 1])
            if done < 0:
                if saved is not None:
                    self._bufs[start_cur] = saved
                self._cur = start_cur
                self.failed_row = j
                raise ConvergenceError(f"{failure.message} (also with {_RETRY_SUBSTEPS[-1]} sub-steps and a relaxed "
                                       f"tolerance {_RELAXED_RTOL:g})", ring=failure.ring,
                                       crank_angle=failure.crank_angle, residual=failure.residual,
                                       iterations=failure.iterations)
            self._bufs[done, pl.S_RETRIES] += 1.0
            if rec.shape[0]:
                output_vector(self._bufs[done], self.n_rings, self._cell_lengths, self._circ, self._sample_cells,
                              rec[j])
            cur, j0 = done, j + 1
            if j0 == n_rows:
                self._commit(done)
                return

    def _retry(self, src: int, row: np.ndarray) -> int:
        """The retries of one failed step from buffer ``src``: the buffer of the result, or -1.

        Halve the sub-steps (2, 4, 8), then accept the stall tolerance with a larger
        iteration cap (physics.md: a physical input never ends a run).
        """
        relaxed = self._numerics.copy()
        relaxed[pl.U_RTOL] = _RELAXED_RTOL
        relaxed[pl.U_MAX_IT] *= 4
        for parts, numerics in [(n, self._numerics) for n in _RETRY_SUBSTEPS] + [(_RETRY_SUBSTEPS[-1], relaxed)]:
            done = self._call(src, row, parts, numerics, self._no_record)
            if done >= 0:
                return done
        # last: where the film load jumps across the applied load (no root), hold the ring at the
        # jump, or at the last point of its closed bracket (counted in :attr:`jump_steps`)
        self._pars[:, JUMP_OK] = 1.0
        try:
            done = self._call(src, row, _RETRY_SUBSTEPS[-1], relaxed, self._no_record)
        finally:
            self._pars[:, JUMP_OK] = 0.0
        if done >= 0:
            self.jump_steps += 1
        return done

    def _call(self, src, rows, parts, numerics, record) -> int:
        return advance_rows(self._bufs, src, rows, parts, self._rings, self._geo, self._visc, numerics, self._work,
                            record, self._cell_lengths, self._circ, self._sample_cells)

    def _commit(self, cur: int) -> None:
        self._cur = cur
        self._cp = None
        self.failed_row = -1

    # ---------------------------------------------------------------- outputs
    @property
    def n_outputs(self) -> int:
        """Length of :meth:`output_vector`: N × 20 ring outputs, 12 pack outputs, M liner films. [-]"""
        return self._n_out

    def output_vector(self) -> np.ndarray:
        """The outputs of the current state as one vector (RING_OUTPUTS per ring, PACK_OUTPUTS, ``liner.h``).

        The FMU's output order (without the fixed ``liner.y``); the array is reused
        by the next call. Before the first step: the initial outputs of :meth:`outputs`.
        """
        buf = self._bufs[self._cur]
        if buf[pl.S_HASOUT] > 0.5:
            output_vector(buf, self.n_rings, self._cell_lengths, self._circ, self._sample_cells, self._out_vec)
        else:
            o = self.outputs()
            rings = [x for r in o.rings for x in r]
            self._out_vec[:] = rings + [float(getattr(o, name)) for name, _, _ in PACK_OUTPUTS] + o.liner_h.tolist()
        return self._out_vec

    @property
    def n_gas_outputs(self) -> int:
        """Length of :meth:`gas_output_vector`: the GAS_OUTPUTS and N - 1 land pressures. [-]"""
        return len(GAS_OUTPUTS) + self.n_rings - 1

    def gas_output_vector(self) -> np.ndarray:
        """The gas outputs of the current state (:data:`ringpack.outputs.GAS_OUTPUTS`, then ``p_land[k]``), SI."""
        return gn.output_vector(self._gas, np.empty(self.n_gas_outputs))

    @property
    def n_oil_outputs(self) -> int:
        """Length of :meth:`oil_output_vector` (:data:`ringpack.outputs.OIL_OUTPUTS`). [-]"""
        return len(OIL_OUTPUTS)

    def oil_output_vector(self) -> np.ndarray:
        """The oil sinks beyond the pack's outputs (:data:`ringpack.outputs.OIL_OUTPUTS`: the evaporated oil), SI."""
        out = np.empty(len(OIL_OUTPUTS))
        oil_outputs(self._bufs[self._cur], self._circ, out)
        return out

    def gas_outputs(self) -> dict:
        """The gas outputs by name (GAS_OUTPUTS) and ``p_land`` (N - 1 land pressures [Pa]) of the current state."""
        vec = self.gas_output_vector()
        out = {name: float(v) for (name, _, _), v in zip(GAS_OUTPUTS, vec)}
        out["p_land"] = vec[len(GAS_OUTPUTS):].copy()
        return out

    def outputs(self) -> PackOutputs:
        """Outputs of the current state without stepping.

        After a step they equal what the step returned. Before the first step
        they describe the initial state: the liner and under-ring oil, and
        each ring at its initial film with no load, flow or friction yet
        (``h_min = h_inlet = h_cav`` = the initial film, everything else 0).
        """
        buf = self._bufs[self._cur]
        n = self.n_rings
        if buf[pl.S_HASOUT] > 0.5:
            rings = tuple(RingOutputs(*r) for r in self._ring_out(buf).tolist())
        else:
            zero = dict.fromkeys(RingOutputs._fields, 0.0)
            sigma = self.model.surface.sigma
            h0 = buf[pl.NS + pl.R_H0 * n:pl.NS + (pl.R_H0 + 1) * n]
            rings = tuple(RingOutputs(**{**zero, "h_min": h, "h_inlet": h, "h_cav": h, "x_cav": float(w),
                                         "h_gap": sigma * expected_gap(h / sigma) if sigma > 0.0 else float(h)})
                          for h, w in zip(h0.tolist(), self._widths))
        pack = np.empty(pl.N_PACK_OUT)
        pack_outputs(buf, n, self._cell_lengths, self._circ, sum(r.F_fric for r in rings), sum(r.P_fric for r in rings),
                     pack)
        p = pack.tolist()
        liner = self._liner_content(buf)[0]
        return PackOutputs(float(buf[pl.S_TIME]), float(buf[pl.S_ANGLE]), rings, *p[:10], int(p[10]), p[11],
                           self.liner_sample_heights, liner[self._sample_cells], *self.oil_output_vector().tolist())


@dataclass(frozen=True)
class Checkpoint:
    """A rollback point of a :class:`PackSimulator` (:meth:`PackSimulator.checkpoint`): a copy of its state."""

    state: PackState
