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
   trailing edge leaves its outlet film on the band it swept.

Every volume moves between named stores, so the budget
``initial + injected = liner + accumulated + under rings + consumed + drained``
closes to rounding at every step. A step that fails (bad input,
:class:`~ringpack.errors.ConvergenceError`) changes nothing: the state is
committed only when every ring has converged.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .errors import ConvergenceError, InputError, check_finite
from .gas import inter_ring_pressures, pressures_from_inputs
from .kinematics import piston_position, piston_velocity
from .liner import inject_triangle, liner_grid, put, remove_band
from .outputs import PackInputs, PackOutputs, RingOutputs
from .packstep import ring_loop, squeeze_coefficients
from .ring import (O_FASP, O_FOIL, O_HA, O_HB, O_HGAP, O_HOUT, O_H0, O_IT, O_PMAX, O_REGIME, O_REL, O_STARVED,
                   O_WASP, O_WOIL, O_XEND, O_XIN, RingKernel, film_volume)
from .flowfactors import expected_gap
from .viscosity import Lubricant

_BACKWARD_TOL = 1e-3  # rad: tolerated crank-angle mismatch against the direction of rotation
_SPLIT_MIN = 0.01     # a dead centre closer than this fraction to a step's end is left at that end
_RETRY_SUBSTEPS = (2, 4, 8)  # sub-steps of a failed step's retries, in this order
_RELAXED_RTOL = 1e-6  # the last retry's force tolerance (the stall tolerance of the force balance)


def dead_centre_split(theta0: float, dtheta: float) -> float | None:
    """Fraction of the step [θ0, θ0 + Δθ] at which it crosses a dead centre θ = kπ, or None.

    Crosshead kinematics without offset: the piston velocity vanishes exactly
    at θ = kπ (TDC for even k, BDC for odd k), ahead (Δθ > 0) or astern
    (Δθ < 0). A dead centre within ``_SPLIT_MIN`` of either end of the step is
    not split off: that sliver (duration below 1 % of the step, where the
    sliding speed is below 1 % of the step's) goes with its neighbour, so no
    step is cut into a part of vanishing length.
    """
    if dtheta == 0.0:
        return None
    lo, hi = (theta0, theta0 + dtheta) if dtheta > 0.0 else (theta0 + dtheta, theta0)
    k = math.ceil(lo / math.pi)
    theta_d = k * math.pi
    if not lo < theta_d < hi:
        return None
    frac = (theta_d - theta0) / dtheta
    if frac < _SPLIT_MIN or frac > 1.0 - _SPLIT_MIN:
        return None
    return frac


@dataclass(frozen=True)
class PackState:
    """Everything that persists between steps (copied on get/set).

    Volumes per unit circumference [m³/m]; films [m]; angles [rad]; time [s].
    The rings are evaluated once per step, at its midpoint: ``h0`` is the film
    of the last evaluation and ``h0_old`` the one before (the squeeze history),
    ``eval_lag`` the time from the last evaluation to the end of the last step
    and ``eval_gap`` the time between the last two evaluations (0: none yet).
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
    liner_h: np.ndarray
    v_consumed: float
    v_drained: float
    v_injected: float
    v_supplied: float
    v_initial: float
    e_fric: float
    retries: int
    last_ring_outputs: tuple

    def copy(self) -> "PackState":
        """Deep copy (arrays copied)."""
        return replace(self, **{f.name: getattr(self, f.name).copy() for f in fields(self)
                                if isinstance(getattr(self, f.name), np.ndarray)})


class PackSimulator:
    """Time-stepping ring-pack simulator; see the module docstring for one step.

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
        stroke = g.stroke
        y_top = self._offsets[0]
        y_bot = stroke + self._offsets[-1] + self._widths[-1]
        margin = max(model.quill.width, 8 * model.liner.cell_size, 0.01 * stroke)
        self.grid = liner_grid(y_top, y_bot, model.liner.cell_size, margin)
        self.quill_height = y_top + model.quill.position * stroke
        m = model.liner.n_samples
        self.liner_sample_heights = y_top + (np.arange(m) + 0.5) * (y_bot - y_top) / m
        self._sample_cells = self.grid.cells_of(self.liner_sample_heights)
        self.n_rings = len(model.rings)
        self.n_liner_samples = m
        self.reset()

    def _stack_kernels(self) -> None:
        """Per-ring kernel arrays stacked for :func:`ringpack.packstep.ring_loop`."""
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
        self._xh0s = np.array([k.xh0 for k in ks])
        num = self.model.numerics
        self._numerics = (num.h0_tol, num.force_rtol, num.max_iterations)
        oil = self.model.oil
        self._visc = np.array([oil.eta_fixed, self._lube.C1, self._lube.C2, oil.density])
        self._flooded = self.model.liner.supply == "flooded"

    # ---------------------------------------------------------------- state
    def reset(self, crank_angle: float = 0.0) -> None:
        """Back to the initial state with the piston at ``crank_angle`` [rad].

        The liner carries the flat initial film ``h_initial`` except under the
        rings: each ring starts with a full film of minimum ``h0`` (at least
        the initial film and 3σ) as its own store, and the liner cells under
        its footprint are emptied over the part the ring covers, so every
        volume is counted once (physics.md §6, initial state). A first step
        that starts at another angle seats the rings there instead.
        """
        mdl = self.model
        crank_angle = check_finite("crank_angle", crank_angle, "rad")
        h_init = mdl.liner.h_initial
        h0 = np.full(self.n_rings, max(h_init, 3.0 * mdl.surface.sigma, 1e-6))
        v_under = np.array([film_volume(k, h) for k, h in zip(self._kernels, h0)])
        liner = np.full(self.grid.n, h_init)
        y_top = self._offsets + piston_position(crank_angle, self._R, self._L)
        for top, width in zip(y_top, self._widths):
            remove_band(liner, self.grid.y0, self.grid.dy, top, top + width)
        v0 = self.grid.volume(liner) + float(v_under.sum())
        n = self.n_rings
        self._state = PackState(0, 0.0, crank_angle, 1.0, False, h0, h0.copy(), 0.0, 0.0, np.zeros(n), v_under,
                                np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((2, n)), np.zeros((2, n)), y_top,
                                liner, 0.0, 0.0, 0.0, 0.0, v0, 0.0, 0, ())

    def get_state(self) -> PackState:
        """A deep copy of the current state."""
        return self._state.copy()

    def set_state(self, state: PackState) -> None:
        """Restore a state obtained from :meth:`get_state` (copied)."""
        if state.h0.shape != (self.n_rings,) or state.liner_h.shape != (self.grid.n,):
            raise InputError("state does not belong to this model (ring count or liner grid differs)")
        self._state = state.copy()

    def checkpoint(self) -> PackState:
        """A rollback point without copying: the current state object itself.

        Valid because a step never modifies a committed state (it copies what it
        changes and commits a new one), so the object stays as it is; pass it
        back to :meth:`restore`. Use :meth:`get_state` for a copy to keep.
        """
        return self._state

    def restore(self, checkpoint: PackState) -> None:
        """Go back to a :meth:`checkpoint` of this simulator (no copy)."""
        self._state = checkpoint

    def serialize(self) -> bytes:
        """The state as plain data (JSON header + raw arrays, :mod:`ringpack.state_codec`)."""
        from .state_codec import state_to_bytes

        return state_to_bytes(self._state)

    def deserialize(self, data: bytes) -> None:
        """Restore a state written by :meth:`serialize`, checked against this simulator's state.

        Raises
        ------
        ringpack.state_codec.StateFormatError
            (an :class:`InputError`) naming what does not match; the state is then unchanged.
        """
        from .state_codec import state_from_bytes

        self.set_state(state_from_bytes(data, self._state))

    # ---------------------------------------------------------------- step
    def _check(self, inputs: PackInputs, dt: float):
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
        s = self._state
        if s.started:
            jump = theta - s.crank_angle
            sense = math.copysign(1.0, omega) if omega != 0.0 else 0.0
            if (sense != 0.0 and jump * sense < -_BACKWARD_TOL) or (sense == 0.0 and abs(jump) > _BACKWARD_TOL):
                raise InputError(
                    f"crank_angle jumps backwards: {theta!r} rad after {s.crank_angle!r} rad at crank_speed "
                    f"{omega!r} rad/s (running {'astern' if omega < 0 else 'ahead' if omega > 0 else 'stopped'})")
        if self.model.gas.land_pressure_from_inputs and self.n_rings > 1:
            p_above, p_below = pressures_from_inputs(inputs.p_cyl, inputs.p_scav, inputs.p_land or ())
        else:
            p_above, p_below = inter_ring_pressures(inputs.p_cyl, inputs.p_scav, self._drops)
        return dt, theta, omega, q_inj, p_above, p_below

    def step(self, inputs: PackInputs, dt: float) -> PackOutputs:
        """Advance one step of ``dt`` [s] with ``inputs`` held over it; outputs at its end."""
        self.advance(inputs, dt)
        return self.outputs()

    def advance(self, inputs: PackInputs, dt: float) -> None:
        """:meth:`step` without building the pack outputs (an FMU's sub-steps before the last).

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
        """
        dt, theta0, omega, q_inj, p_above, p_below = self._check(inputs, dt)
        if not self._state.started and abs(theta0 - self._state.crank_angle) > _BACKWARD_TOL:
            self.reset(theta0)  # the first step starts elsewhere: seat the rings there
        checkpoint = self._state
        args = (inputs, q_inj, p_above, p_below)
        try:
            self._advance_parts(1, theta0, omega, dt, self._numerics, *args)
            return
        except ConvergenceError as exc:
            failure = exc
            self._state = checkpoint
        except BaseException:
            self._state = checkpoint  # a failed step changes nothing
            raise
        # retries (physics.md: a physical input never ends a run): halve the sub-steps, then
        # accept the stall tolerance with a larger iteration cap; a failure after that is raised
        h0_tol, _, max_iter = self._numerics
        ladder = [(n, self._numerics) for n in _RETRY_SUBSTEPS]
        ladder.append((_RETRY_SUBSTEPS[-1], (h0_tol, _RELAXED_RTOL, 4 * max_iter)))
        for n, numerics in ladder:
            try:
                self._advance_parts(n, theta0, omega, dt, numerics, *args)
            except ConvergenceError:
                self._state = checkpoint
                continue
            except BaseException:
                self._state = checkpoint
                raise
            self._state = replace(self._state, retries=checkpoint.retries + 1)
            return
        raise ConvergenceError(f"{failure.message} (also with {_RETRY_SUBSTEPS[-1]} sub-steps and a relaxed "
                               f"tolerance {_RELAXED_RTOL:g})", ring=failure.ring, crank_angle=failure.crank_angle,
                               residual=failure.residual, iterations=failure.iterations)

    def _advance_parts(self, n, theta0, omega, dt, numerics, inputs, q_inj, p_above, p_below) -> None:
        """``n`` equal sub-steps of the step, each split at a dead centre it contains."""
        h = dt / n
        for j in range(n):
            start = theta0 + j * omega * h
            frac = dead_centre_split(start, omega * h)
            if frac is None:
                self._advance(inputs, start, omega, h, q_inj, p_above, p_below, numerics)
            else:
                self._advance(inputs, start, omega, frac * h, q_inj, p_above, p_below, numerics)
                self._advance(inputs, start + frac * omega * h, omega, (1.0 - frac) * h, q_inj, p_above, p_below,
                              numerics)

    def _advance(self, inputs, theta0, omega, dt, q_inj, p_above, p_below, numerics) -> None:
        """One step (or part of a step) within which the sliding direction does not change."""
        s = self._state
        grid = self.grid
        theta1 = theta0 + omega * dt
        theta_mid = theta0 + 0.5 * omega * dt
        v = piston_velocity(theta_mid, omega, self._R, self._L)
        u = -v
        direction = s.direction if u == 0.0 else math.copysign(1.0, u)
        y_top_old = s.y_top
        y_top_mid = self._offsets + piston_position(theta_mid, self._R, self._L)
        y_top_new = self._offsets + piston_position(theta1, self._R, self._L)
        liner = s.liner_h.copy()
        v_acc = s.v_acc.copy()
        v_cons, v_drain = s.v_consumed, s.v_drained
        n = self.n_rings
        thesis = self.model.numerics.thesis_mode
        reversal = s.started and direction != s.direction
        if reversal:  # dead centre: book accumulated oil
            for k in range(n):
                vol = v_acc[k]
                if vol == 0.0:
                    continue
                if s.direction > 0:  # end of upstroke (TDC): oil sits on the top side
                    if k == 0 or thesis:
                        v_cons += vol
                    else:
                        put(liner, grid.y0, grid.dy, y_top_old[k] - grid.dy, y_top_old[k], vol)
                else:  # end of downstroke (BDC): oil sits on the bottom side
                    edge = y_top_old[k] + self._widths[k]
                    if k == n - 1 or thesis:
                        v_drain += vol
                    else:
                        put(liner, grid.y0, grid.dy, edge, edge + grid.dy, vol)
                v_acc[k] = 0.0
        v_inj = q_inj * dt / self._circ
        inject_triangle(liner, grid.y0, grid.dy, self.quill_height, self.model.quill.width, v_inj)
        h0 = s.h0.copy()
        h0_old = s.h0_old.copy()
        v_under = s.v_under.copy()
        v_passed = s.v_passed.copy()
        books = np.array([s.v_supplied])
        a_frac = s.a_frac.copy()
        a_prev = s.a_prev.copy()
        h_flood = s.h_flood.copy()  # last two flooded solutions, for the Newton start
        deposit = s.deposit.copy()  # each ring's last outlet film and where it was left
        if reversal:
            deposit[:] = 0.0
            # the inlet positions were measured from the former leading edges: start afresh
            a_frac[:] = 0.0
            a_prev[:] = 0.0
        spacing = s.eval_lag + 0.5 * dt
        squeeze = np.array(squeeze_coefficients(spacing, s.eval_gap))
        h0_tol, rtol, max_iter = numerics
        failed = ring_loop(direction, u, dt, squeeze, y_top_old, y_top_mid, y_top_new, self._widths, self._xh0s,
                           self._p_spring, np.asarray(p_above, dtype=float), np.asarray(p_below, dtype=float),
                           inputs.T_liner_top, inputs.T_liner_bottom - inputs.T_liner_top, self._offsets[0],
                           self.model.geometry.stroke, self._visc, self._flooded, liner, grid.y0, grid.dy, v_acc,
                           v_under, v_passed, books, h0, h0_old, a_frac, a_prev, h_flood, deposit, h0_tol, rtol,
                           max_iter, self._pars,
                           self._tx2d, self._tf2d, self._ntab, self._faces, self._cums, self._ress, self._outs)
        if failed >= 0:
            out = self._outs[failed]
            raise ConvergenceError("ring force balance did not converge", ring=failed + 1, crank_angle=theta_mid,
                                   residual=out[O_REL], iterations=int(out[O_IT]))
        rings = self._ring_outputs(v, v_acc, v_passed)
        p_total = sum(r.P_fric for r in rings)  # midpoint power: E_fric by the midpoint rule
        self._state = PackState(s.step + 1, s.time + dt, theta1, direction, True, h0, h0_old, 0.5 * dt, spacing,
                                v_acc, v_under, v_passed, a_frac, a_prev, h_flood, deposit, y_top_new, liner, v_cons,
                                v_drain, s.v_injected + v_inj, float(books[0]), s.v_initial, s.e_fric + p_total * dt,
                                s.retries, rings)

    def _ring_outputs(self, v: float, v_acc: np.ndarray, v_passed: np.ndarray) -> tuple:
        """Ring outputs of the step just solved (rows of the kernels' ``out``).

        ``v`` the piston velocity at the evaluation point [m/s], ``v_acc`` and
        ``v_passed`` the ring volumes after the step [m³/m].
        """
        circ = self._circ
        ring_out = []
        for k, out in enumerate(self._outs):
            f_oil, f_asp = float(out[O_FOIL]) * circ, float(out[O_FASP]) * circ
            f = f_oil + f_asp
            o = out.tolist()
            # positional, in RING_OUTPUTS order (h_min ... residual)
            ring_out.append(RingOutputs(o[O_H0], o[O_HGAP], o[O_HA], o[O_HB], o[O_HOUT], o[O_XIN], o[O_XEND],
                                        o[O_PMAX], o[O_WOIL], o[O_WASP], f_oil, f_asp, f, abs(f * v),
                                        float(v_acc[k]) * circ, float(v_passed[k]) * circ, o[O_STARVED],
                                        o[O_REGIME], o[O_IT], o[O_REL]))
        return tuple(ring_out)

    def _outputs(self, s: PackState, f_total: float, p_total: float) -> PackOutputs:
        """Pack outputs of state ``s`` (its ring outputs, the totals given, budget from the stores)."""
        circ = self._circ
        v_liner = self.grid.volume(s.liner_h)
        v_acc, v_under = float(s.v_acc.sum()), float(s.v_under.sum())
        stores = v_liner + v_acc + v_under + s.v_consumed + s.v_drained
        source = s.v_initial + s.v_injected + s.v_supplied
        budget = (stores - source) / max(s.v_initial + s.v_injected, abs(s.v_supplied), 1e-300)
        return PackOutputs(
            time=s.time, crank_angle=s.crank_angle, rings=s.last_ring_outputs, F_fric=f_total, P_fric=p_total,
            E_fric=s.e_fric, V_liner=v_liner * circ, V_acc_total=v_acc * circ, V_under_rings=v_under * circ,
            V_consumed=s.v_consumed * circ, V_drained=s.v_drained * circ, V_injected=s.v_injected * circ,
            V_supplied=s.v_supplied * circ, retries=s.retries, budget_error=budget, liner_y=self.liner_sample_heights, liner_h=s.liner_h[self._sample_cells])

    def outputs(self) -> PackOutputs:
        """Outputs of the current state without stepping.

        After a step they equal what the step returned. Before the first step
        they describe the initial state: the liner and under-ring oil, and
        each ring at its initial film with no load, flow or friction yet
        (``h_min = h_inlet = h_cav`` = the initial film, everything else 0).
        """
        s = self._state
        if s.last_ring_outputs:
            return self._outputs(s, sum(r.F_fric for r in s.last_ring_outputs),
                                 sum(r.P_fric for r in s.last_ring_outputs))
        zero = dict.fromkeys(RingOutputs._fields, 0.0)
        sigma = self.model.surface.sigma
        rings = tuple(RingOutputs(**{**zero, "h_min": h, "h_inlet": h, "h_cav": h, "x_cav": float(w),
                                     "h_gap": sigma * expected_gap(h / sigma) if sigma > 0.0 else float(h)})
                      for h, w in zip(s.h0, self._widths))
        return self._outputs(replace(s, last_ring_outputs=rings), 0.0, 0.0)
