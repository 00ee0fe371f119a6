"""Per-cycle summary of a run (the ``/cycle`` channel and the summary table).

Bookkeeping only, from the FMUs' own outputs: differences of the ring pack's
cumulative counters (friction energy, oil consumed/evaporated/drained/injected)
over a cycle, the oil still in the model (on the liner, in the banks, in the films
under the rings) at the cycle's start and end and its change over the cycle (the oil
retained), extremes of the minimum film,
and sums of step values times the communication step for the shaft energy and
the asperity share. No physics is recomputed.

A cycle is the stretch over which the Engine's ``cycle`` output keeps one
value; each communication step is booked to the cycle its end belongs to, so
the cycles partition the run exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable

from .observers import Outcome, RunInfo
from .scenario import RunSpec, SummarySpec, VarRef
from .system import System

__all__ = ["CYCLE_FIELDS", "CycleObserver", "summary_variables"]

#: (field, unit, description) of one ``/cycle`` message.
CYCLE_FIELDS = (
    ("cycle", "-", "engine cycle counter (the Engine's `cycle` output)"),
    ("complete", "-", "true when the whole cycle lies inside the run (to half a step at its ends)"),
    ("t_start", "s", "simulation time at the start of the cycle"),
    ("t_end", "s", "simulation time at the end of the cycle"),
    ("load_mean", "-", "mean engine load set point"),
    ("speed_mean_rpm", "rpm", "mean crank speed"),
    ("E_fric", "J", "ring-pack friction energy"),
    ("P_fric_mean", "W", "mean ring-pack friction power"),
    ("film_min", "m", "smallest film of any ring: the expected film gap ring[k].h_gap where the ring pack "
                      "has it, else the minimum film ring[k].h_min (the /cycle channel's metadata says which)"),
    ("film_ring", "-", "ring with that smallest film (1 = top ring)"),
    ("asperity_share", "-", "asperity share of the friction energy, sum_k |F_asp,k v| / sum_k P_fric,k"),
    ("E_shaft", "J", "shaft work of the cylinder"),
    ("V_injected", "m3", "oil injected into the ring pack"),
    ("V_consumed", "m3", "oil consumed (lost to the combustion chamber)"),
    ("V_drained", "m3", "oil drained (scraped to the scavenge space)"),
    ("V_evaporated", "m3", "oil evaporated from the liner film above the top ring (the ring pack's V_evaporated; "
                           "0 with its evaporation off, NaN from a ring pack without that output)"),
    ("V_retained", "m3", "change of the oil in the model (liner, banks, films) over the cycle, end minus start: "
                         "V_injected = V_consumed + V_evaporated + V_drained + V_retained"),
    ("V_liner", "m3", "oil on the liner at the end of the cycle"),
    ("V_banks", "m3", "oil in the banks in front of the rings at the end of the cycle"),
    ("V_films", "m3", "oil in the films under the rings at the end of the cycle"),
    ("V_model_start", "m3", "oil in the model (liner, banks, films) at the start of the cycle"),
    ("consumption", "g/kWh", "cylinder-oil consumption, rho V_consumed / E_shaft"),
    ("feed_rate", "g/kWh", "oil delivered per shaft energy, rho V_injected / E_shaft"),
    ("evaporation", "g/kWh", "oil evaporated per shaft energy, rho V_evaporated / E_shaft"),
    ("drain_rate", "g/kWh", "oil drained per shaft energy, rho V_drained / E_shaft"),
    ("retained", "g/kWh", "change of the oil in the model (liner, banks, films) over the cycle per shaft energy: "
                          "feed_rate = consumption + evaporation + drain_rate + retained"),
    ("budget_error_max", "-", "largest |budget_error| the ring pack reported in the cycle"),
)

_ENGINE = ("cycle", "shaft_power", "piston_velocity")
_PACK = ("E_fric", "V_consumed", "V_drained", "V_injected", "budget_error", "V_liner", "V_acc_total", "V_under_rings")
#: The ring pack's volumes of oil still in the model, (row key, FMU output).
_HELD = (("V_liner", "V_liner"), ("V_banks", "V_acc_total"), ("V_films", "V_under_rings"))
_RING = ("F_fric_asp", "P_fric")
#: The ring pack's evaporated oil, read where the ring pack has it (RingPack builds before issue 22b do not).
_EVAPORATED = ("V_evaporated",)
_COUNTERS = ("E_fric", "V_consumed", "V_drained", "V_injected")


def summary_variables(summary: SummarySpec, run: RunSpec, rings: Iterable[int],
                      film: str = "h_min", evaporated: bool = False) -> list[tuple[str, VarRef]]:
    """(scenario key, variable) pairs the per-cycle summary reads every step.

    ``film``: the ring output reported as the smallest film (``h_gap`` or ``h_min``); ``evaporated``: the
    ring pack has ``V_evaporated`` (read too).
    """
    refs = [(f"summary.engine ({name})", VarRef(summary.engine, name)) for name in _ENGINE]
    refs += [(f"summary.ringpack ({name})", VarRef(summary.ringpack, name))
             for name in _PACK + (_EVAPORATED if evaporated else ())]
    refs += [(f"summary.ringpack (ring[{k}].{name})", VarRef(summary.ringpack, f"ring[{k}].{name}"))
             for k in rings for name in (film,) + _RING]
    refs.append(("run.crank_speed", run.crank_speed))
    return refs


@dataclass
class _Acc:
    cycle: float
    complete: bool
    t_start_ns: int
    base: dict[str, float]
    t_end_ns: int = 0
    last: dict[str, float] = field(default_factory=dict)
    n: int = 0
    load: float = 0.0
    speed: float = 0.0
    film_min: float = math.inf
    film_ring: int = 0
    e_asp: float = 0.0
    e_fric_rings: float = 0.0
    e_shaft: float = 0.0
    budget: float = 0.0
    theta_start: float = 0.0
    theta: float = 0.0
    omega: float = 0.0
    held_start: float = 0.0
    held: dict[str, float] = field(default_factory=dict)


class CycleObserver:
    """Builds one summary row per engine cycle; calls ``on_cycle`` with each finished row.

    Rows are dicts with the keys of :data:`CYCLE_FIELDS`; ``rows`` keeps them all.
    """

    def __init__(self, on_cycle: Iterable[Callable[[dict], None]] = ()):
        self.on_cycle = list(on_cycle)
        self.rows: list[dict] = []
        self._acc: _Acc | None = None

    def wants(self, system: System):
        s = system.scenario
        self._s = s.summary
        self._rings = system.rings
        self._k = {name: str(VarRef(self._s.engine, name)) for name in _ENGINE}
        self._evaporated = system.evaporated
        self._counters = _COUNTERS + (_EVAPORATED if system.evaporated else ())
        self._k.update({name: str(VarRef(self._s.ringpack, name))
                        for name in _PACK + (_EVAPORATED if system.evaporated else ())})
        self.film = system.film
        self._ring_keys = [(k, *(f"{self._s.ringpack}.ring[{k}].{n}" for n in (system.film,) + _RING))
                           for k in self._rings]
        self._speed = str(s.run.crank_speed)
        self._angle = str(s.run.crank_angle)
        return ([(ref, 1) for _, ref in summary_variables(self._s, s.run, self._rings, system.film,
                                                           system.evaporated)]
                + [(s.run.crank_angle, 1)])

    def start(self, info: RunInfo) -> None:
        if self._s.oil_density is not None:
            self.density = self._s.oil_density
        else:
            self.density = float(info.parameters[str(self._s.oil_density_from)])
        self._h = info.step_ns * 1e-9
        self._acc = None

    def _open(self, t_ns: int, values: dict[str, float], complete: bool) -> _Acc:
        base = {name: values[self._k[name]] for name in self._counters}
        theta = values[self._angle]
        held = self._held(values)
        return _Acc(cycle=values[self._k["cycle"]], complete=complete, t_start_ns=t_ns, base=base,
                    t_end_ns=t_ns, last=dict(base), theta_start=theta, theta=theta,
                    held_start=sum(held.values()), held=held)

    def _held(self, values: dict[str, float]) -> dict[str, float]:
        return {key: values[self._k[name]] for key, name in _HELD}

    def step(self, n: int, t_ns: int, values: dict[str, float]) -> None:
        k = self._k
        if n == 0:   # the first cycle is whole only if the run starts at a cycle boundary (TDC)
            at_tdc = abs(math.remainder(values[self._angle], 2.0 * math.pi)) < 1e-9
            self._acc = self._open(t_ns, values, complete=at_tdc)
            return
        acc = self._acc
        if values[k["cycle"]] != acc.cycle:
            self._close(acc)
            acc = self._acc = _Acc(cycle=values[k["cycle"]], complete=True, t_start_ns=acc.t_end_ns,
                                   base=dict(acc.last), t_end_ns=acc.t_end_ns, last=dict(acc.last),
                                   theta_start=acc.theta, theta=acc.theta,
                                   held_start=sum(acc.held.values()), held=dict(acc.held))
        h = self._h
        v = values[k["piston_velocity"]]
        acc.n += 1
        acc.t_end_ns = t_ns
        acc.theta = values[self._angle]
        acc.omega = values[self._speed]
        acc.load += values["load"]
        acc.speed += values[self._speed]
        acc.e_shaft += values[k["shaft_power"]] * h
        acc.budget = max(acc.budget, abs(values[k["budget_error"]]))
        for ring, kh, kasp, kp in self._ring_keys:
            hm = values[kh]
            if hm < acc.film_min:
                acc.film_min, acc.film_ring = hm, ring
            acc.e_asp += abs(values[kasp] * v) * h
            acc.e_fric_rings += values[kp] * h
        for name in acc.last:
            acc.last[name] = values[k[name]]
        acc.held = self._held(values)

    def _close(self, acc: _Acc) -> None:
        if acc.n == 0:
            return
        duration = (acc.t_end_ns - acc.t_start_ns) * 1e-9
        d = {name: acc.last[name] - acc.base[name] for name in acc.base}
        kwh = acc.e_shaft / 3.6e6
        evaporated = d.get("V_evaporated", math.nan)
        held_change = sum(acc.held.values()) - acc.held_start

        def per_kwh(volume):
            return self.density * volume * 1e3 / kwh if kwh > 0 else math.nan
        row = {
            "cycle": acc.cycle, "complete": acc.complete,
            "t_start": acc.t_start_ns * 1e-9, "t_end": acc.t_end_ns * 1e-9,
            "load_mean": acc.load / acc.n,
            "speed_mean_rpm": acc.speed / acc.n * 30.0 / math.pi,
            "E_fric": d["E_fric"], "P_fric_mean": d["E_fric"] / duration if duration > 0 else math.nan,
            "film_min": acc.film_min, "film_ring": acc.film_ring,
            "asperity_share": acc.e_asp / acc.e_fric_rings if acc.e_fric_rings > 0 else math.nan,
            "E_shaft": acc.e_shaft,
            "V_injected": d["V_injected"], "V_consumed": d["V_consumed"], "V_drained": d["V_drained"],
            "V_evaporated": evaporated, "V_retained": held_change,
            **acc.held, "V_model_start": acc.held_start,
            "consumption": per_kwh(d["V_consumed"]),
            "feed_rate": per_kwh(d["V_injected"]),
            "evaporation": per_kwh(evaporated),
            "drain_rate": per_kwh(d["V_drained"]),
            "retained": per_kwh(held_change),
            "budget_error_max": acc.budget,
        }
        self.rows.append(row)
        for callback in self.on_cycle:
            callback(row)

    def finish(self, outcome: Outcome) -> None:
        """Close the last cycle: whole only if the run ended within half a step of its end."""
        acc = self._acc
        if acc is not None:
            short = 2.0 * math.pi - abs(acc.theta - acc.theta_start)
            acc.complete = acc.complete and short < 0.5 * abs(acc.omega) * self._h
            self._close(acc)
            self._acc = None
