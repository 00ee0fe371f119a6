"""The oil under the rings and the oil budget over a long run under the engine (issue 19, docs/physics.md §6).

The 4T50ME-X engine model at 75 % load drives the 4-ring pack every 1° (sub-stepped as
RingPack.fmu does), the quill injecting 350 mm³ every second cycle, from the flat 5 µm
start-up film (the pack file's), for 80 revolutions (and 50 with the film that carries its content,
``[numerics] film = "mass_conserving"``: periodic from revolution 41, measured 2026-12-23, and again
with its BDF2 step 2026-12-24; from revolution 43 since its cavities hold the gas of their edges, later
that day). Asserted at every 4th communication step: the oil the
pack books under the rings is at most what their films hold (their full-film capacity at the
current films, ``ringpack.ring.film_volume``; before issue 19 the store grew to 8-31 times
that); at every step: the budget closes to rounding. Over the
run: the oil in the model reaches a periodic state (per feed period of two revolutions the
oil in the model changes by less than 1 % of the feed, and the feed leaves as consumed plus
drained (and evaporated) within 1 %) — measured 2026-12-23: from revolution 43 at 75 % load, from
revolution 47 at 50 % (``--load 0.5``); with the evaporation on from revolution 45 at 75 % load; with the gas
network (``--gas network``) from revolution 7, with it and the evaporation from 23 (re-measured on the graded
liner grid with the rings' collapse valves; 43, still drifting, before them). The fixture's fourth run is the
gas network's (24 revolutions), so the store's bound is checked under the network's land pressures too. Not
marked soak (about 100 s for the four runs). The script prints the budget per period, and at the end the
worst of the same checks over its run (the store against the films' capacity at every 4th step, the budget
at every step):

    .venv/bin/python tests/soak/test_oil_budget.py [--cycles 300] [--load 0.5]
    .venv/bin/python tests/soak/test_oil_budget.py --cycles 6 --per-revolution --film mass_conserving [--max-step 0.125]
    .venv/bin/python tests/soak/test_oil_budget.py --cycles 100 --load 0.75 --evaporation [--evaporation-set boiling_point=823.15]
    .venv/bin/python tests/soak/test_oil_budget.py --cycles 100 --load 0.75 --gas network [--evaporation]
    .venv/bin/python tests/soak/test_oil_budget.py --cycles 80 --jumps [--gas network]

``--evaporation`` switches the liner film's evaporation on (``[evaporation] model = "lumped"``, the pack
file's parameters or ``--evaporation-set`` ones, SI) and adds the evaporated oil to the split of the feed,
in mm³ and in g/kWh of the engine's shaft work (docs/physics.md, "Oil lost by evaporation").
``--gas network`` computes the land pressures with the pack's gas network (``[gas] model = "network"``,
the pack file's end gaps, C_d and land clearance, as ``models/scenario_network.toml`` runs it; the
engine's cylinder and scavenge pressures drive it) instead of the pressure drops, and prints the
network's blow-by of the last revolution and its gas budget at the end. Every run ends with the
revolution from which the oil in the model changes by less than 1 % of the feed per feed period to
the end of the run, and the split of the feed over the last five feed periods (smallest–largest).
"""
from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

from enginemodel.engine import EngineSimulator
from enginemodel.parameters import load_engine_params
from fmi_support.substep import substep_count
from ringpack import PackSimulator, load_model
from ringpack.ring import REGIME_COLLAPSED, film_volume
from test_step_convergence import COMM_DEG, MODELS, _engine_inputs

CYCLES = 80
STORES = ("V_liner", "V_acc_total", "V_under_rings")


def budget_run(cycles: int = CYCLES, load: float = 0.75, check=None, numerics=None, extra=False,
               evaporation=None, gas=None, split=False) -> np.ndarray:
    """Per revolution: (injected, consumed, drained, oil in the model at its end) [m³]; ``check(sim)`` each step.

    ``numerics``: changes to the pack's ``[numerics]`` (e.g. ``film="mass_conserving"``); with ``extra``
    two more columns, the friction energy of the revolution [J] and the oil under the rings at its end [m³].
    ``evaporation``: changes to the pack's ``[evaporation]`` (e.g. ``model="lumped"``); given, or with
    ``split``, two more columns last, the oil evaporated in the revolution [m³] and the engine's shaft work
    in it [J]. ``gas``: changes to the pack's ``[gas]`` (e.g. ``model="network"``).
    """
    model = load_model(MODELS / "4t50mex_pack4.toml")
    if numerics:
        model = dataclasses.replace(model, numerics=dataclasses.replace(model.numerics, **numerics))
    if evaporation is not None:
        model = dataclasses.replace(model, evaporation=dataclasses.replace(model.evaporation, **evaporation))
    if gas is not None:
        model = dataclasses.replace(model, gas=dataclasses.replace(model.gas, **gas))
    eng = EngineSimulator(load_engine_params(MODELS / "engine_4t50mex.toml"))
    sim = PackSimulator(model)
    h = math.radians(COMM_DEG) / abs(eng.outputs().crank_speed)
    rows = []
    shaft = 0.0
    while len(rows) < cycles:   # revolutions by the crank angle (the engine slows at part load: steps < 1°)
        o = eng.outputs()
        n = substep_count(o.crank_speed, h, model.numerics.max_step_angle, model.numerics.max_step_time)
        sim.advance_substeps(_engine_inputs(o, model, h), h, n)
        shaft += o.shaft_power * h
        eng.step(load, h)
        if check is not None:
            check(sim)
        out = sim.outputs()
        if out.crank_angle >= 2.0 * math.pi * (len(rows) + 1) - 1e-9:
            rows.append((out.V_injected, out.V_consumed, out.V_drained, sum(getattr(out, k) for k in STORES),
                         out.E_fric, out.V_under_rings, out.V_evaporated, shaft))
    a = np.array(rows)
    table = np.column_stack([np.diff(a[:, :3], axis=0, prepend=0.0), a[:, 3]])
    if extra:
        table = np.column_stack([table, np.diff(a[:, 4], prepend=0.0), a[:, 5]])
    if evaporation is not None or split:
        table = np.column_stack([table, np.diff(a[:, 6:8], axis=0, prepend=0.0)])
    return table


def period_changes(per_rev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per feed period (two revolutions: 1-2, 3-4, ...): the oil fed and the change of the oil in the model
    over it (end of the period minus end of the one before; the first from an empty model) [m³]."""
    n = per_rev.shape[0] // 2
    fed = per_rev[:2 * n, 0].reshape(n, 2).sum(axis=1)
    held = per_rev[1:2 * n:2, 3]
    return fed, np.diff(held, prepend=0.0)


def periodic_from(per_rev: np.ndarray, tolerance: float = 0.01) -> int | None:
    """First revolution of the first feed period from which on every period changes the oil in the model by
    less than ``tolerance`` of the oil fed in it [-]; None if the last period does not."""
    fed, change = period_changes(per_rev)
    settled = np.abs(change) < tolerance * fed
    if settled.size == 0 or not settled[-1]:
        return None
    first = settled.size - int(np.argmin(settled[::-1])) if not settled.all() else 0
    return 2 * first + 1


class StoreCheck:
    """Called after every communication step (``budget_run``'s ``check``): the worst budget error over the run,
    and at every ``every``-th step the store under the rings against their films' full-film capacity at the
    current films (``over``: the largest (store − capacity)/capacity), the smallest store of any ring
    (``under_min``) and the smallest bank in front of any ring (``bank_min``) [m³/m], and the most the films' solutions held beyond the store, summed over the rings
    (``short``, ``PackState.v_short`` times the circumference [m³]; the quasi-steady film does not carry its
    content, docs/physics.md "The oil under the rings"). ``sim`` the last simulator seen."""

    def __init__(self, every: int = 4):
        self.every = every
        self.worst = {"over": -np.inf, "budget": 0.0, "step": 0, "under_min": 0.0, "bank_min": 0.0, "short": 0.0}
        self.sim = None

    def __call__(self, sim) -> None:
        self.sim = sim
        worst = self.worst
        out = sim.outputs()
        worst["budget"] = max(worst["budget"], abs(out.budget_error))
        worst["step"] += 1
        if worst["step"] % self.every:
            return
        state = sim.get_state()
        circ = math.pi * sim.model.geometry.bore
        capacity = sum(film_volume(k, h) for k, h in zip(sim._kernels, state.h0)) * circ
        worst["over"] = max(worst["over"], (out.V_under_rings - capacity) / capacity)
        worst["under_min"] = min(worst["under_min"], float(state.v_under.min()))
        worst["bank_min"] = min(worst["bank_min"], float(state.v_acc.min()))
        worst["short"] = max(worst["short"], state.v_short * circ)


class JumpLog:
    """The films that jump: after every communication step (``budget_run``'s ``check``), each ring whose
    expected gap h_gap more than doubled in the step (the rings 3 and 4 of ``make demo``'s films.png), with
    the crank angle [deg], the gaps before and after [m], the oil booked under the ring in the step [m³/m],
    its full-film capacity's growth [m³/m] (``ringpack.ring.film_volume``) and its starved flag before and
    after (``rows``). A starved ring that meets oil may jump; a film that rose with nothing booked under it
    would be a film without its oil (docs/physics.md, "The films that jump")."""

    def __init__(self):
        self.rows = []
        self._last = None

    def __call__(self, sim) -> None:
        out = sim.outputs()
        state = sim.get_state()
        now = ([r.h_gap for r in out.rings], state.h0.copy(), state.v_under.copy(), [r.starved for r in out.rings],
               [r.regime for r in out.rings])
        last, self._last = self._last, now
        if last is None:
            return
        for k, kernel in enumerate(sim._kernels):
            if now[0][k] > 2.0 * last[0][k]:
                self.rows.append((math.degrees(out.crank_angle), k + 1, last[0][k], now[0][k],
                                  now[2][k] - last[2][k], film_volume(kernel, now[1][k]) - film_volume(kernel, last[1][k]),
                                  last[3][k], now[3][k], now[4][k]))

    def summary(self, circ: float) -> str:
        """The jumps per ring, where in the revolution, how many started starved, and the oil booked to them."""
        a = np.array(self.rows).reshape(-1, 9)
        collapsed = a[:, 8] == REGIME_COLLAPSED
        a = a[~collapsed]
        lead = f"{int(collapsed.sum())} rings collapsed to their groove clearance (not films); "
        if not len(a):
            return lead + "no film more than doubled within a step"
        rings = ", ".join(f"ring {k}: {int((a[:, 1] == k).sum())}" for k in sorted(set(a[:, 1].astype(int))))
        angles = np.sort(np.unique(np.round(a[:, 0] % 360.0)))
        booked = a[:, 4] * circ * 1e9
        share = a[:, 4] / a[:, 5]
        empty = int((share < 1e-3).sum())
        return (lead + f"{len(a)} films more than doubled within a step ({rings}; at crank angles {angles.min():.0f}-"
                f"{angles.max():.0f} deg within the revolution: {' '.join(f'{v:.0f}' for v in angles)}); "
                f"starved before: {int((a[:, 6] > 0.5).sum())}, fed after: {int((a[:, 7] < 0.5).sum())}; "
                f"h_gap {a[:, 2].min() * 1e6:.2f}-{a[:, 2].max() * 1e6:.2f} -> {a[:, 3].min() * 1e6:.2f}-"
                f"{a[:, 3].max() * 1e6:.2f} um; booked under the ring in the step {booked.min():.2f}-{booked.max():.2f}"
                f" mm3 ({share.min():.3f}-{share.max():.3f} of its full-film capacity's growth); with nothing "
                f"booked (below 1e-3 of that growth): {empty}")


@pytest.fixture(scope="module", params=[("reynolds", CYCLES, None, None), ("mass_conserving", 50, None, None),
                                        ("reynolds", 60, {"model": "lumped"}, None),
                                        ("reynolds", 24, None, {"model": "network"})],
                ids=lambda p: p[0] + ("+evaporation" if p[2] else "") + ("+gas-network" if p[3] else ""))
def run(request):
    """(per revolution, worst values) of a run with each film: the quasi-steady one over 80 revolutions, the
    mass-conserving one (``ringpack.masscons``, periodic from revolution 43) over 50, the quasi-steady one
    with the liner film evaporating (``[evaporation] model = "lumped"``, periodic from revolution 45) over 60,
    and the quasi-steady one with the gas network's land pressures (``[gas] model = "network"``, periodic
    from revolution 7) over 24."""
    film, cycles, evaporation, gas = request.param
    check = StoreCheck()
    return budget_run(cycles, check=check, numerics={"film": film}, evaporation=evaporation, gas=gas), check.worst


def test_the_oil_under_the_rings_is_at_most_what_their_films_hold(run):
    _, worst = run
    # the capacity by a 201-point trapezoid, the store by the face cells: 1e-3 covers the quadrature
    assert worst["over"] <= 1e-3, worst
    # and never below empty (a film flowing back out of its inlet gives at most what it holds)
    assert worst["under_min"] >= -1e-18, worst


def test_no_ring_takes_more_oil_than_arrived(run):
    """Issue 19 item 3 from outside: no film takes more than arrived in front of it (the starved film books
    min(q_a dt, V_avail); the mass-conserving film's edge runs dry where its pressure would draw more), so the
    bank left in front of every ring is never negative (rounding apart; the film that carries its content took
    up to 0.9e-9 m³/m too much at a dead centre before its dry edge). That it never books what the film did
    not take is the store's bound above."""
    _, worst = run
    assert worst["bank_min"] >= -1e-18, worst


def test_the_budget_closes_at_every_step(run):
    _, worst = run
    assert worst["budget"] <= 1e-12, worst


def test_a_periodic_state_by_the_end_of_the_run(run):
    per_rev, _ = run
    # the last two feed periods (two revolutions each); with the evaporation, its column (4) is a sink too
    sinks = (1, 2, 4) if per_rev.shape[1] == 6 else (1, 2)
    period = per_rev[-4:].reshape(2, 2, per_rev.shape[1])
    for p in period:
        feed = p[:, 0].sum()
        change = p[-1, 3] - (per_rev[-5, 3] if p is period[0] else period[0][-1, 3])
        assert feed > 0.0
        assert abs(change) <= 0.01 * feed, (change, feed)
        assert abs(feed - sum(p[:, j].sum() for j in sinks)) <= 0.01 * feed, p
    if per_rev.shape[1] == 6:   # the evaporation takes a few per cent of the feed at 75 % load
        assert 0.01 * feed < p[:, 4].sum() < 0.1 * feed, p


def test_the_periodic_state_starts_at_the_first_period_that_stays_settled():
    """periodic_from (what the script reports) on made-up revolutions: 175 mm³ fed per revolution, the oil in
    the model at the end of the four feed periods 100, 150, 152, 153 mm³ (changes 100, 50, 2, 1: below 1 % of
    the 350 mm³ fed from the third period, revolution 5); a last period that moves again: not reached."""
    held = np.repeat([100.0, 150.0, 152.0, 153.0], 2) * 1e-9
    per_rev = np.column_stack([np.full(8, 175e-9), np.zeros(8), np.zeros(8), held])
    assert periodic_from(per_rev) == 5
    assert periodic_from(per_rev[:6]) == 5
    moved = per_rev.copy()
    moved[6:, 3] = 160e-9
    assert periodic_from(moved) is None
    fed, change = period_changes(per_rev)
    np.testing.assert_allclose(change * 1e9, [100.0, 50.0, 2.0, 1.0])
    np.testing.assert_allclose(fed * 1e9, 350.0)


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="per feed period: injected, consumed, drained, change in the model")
    ap.add_argument("--cycles", type=int, default=CYCLES)
    ap.add_argument("--load", type=float, default=0.75)
    ap.add_argument("--film", choices=("reynolds", "mass_conserving", "mass_conserving_euler"), default="reynolds")
    ap.add_argument("--max-step", type=float, default=None, help="largest internal step [deg] (default: the pack's)")
    ap.add_argument("--per-revolution", action="store_true",
                    help="per revolution: consumed, drained, friction energy, oil under the rings")
    ap.add_argument("--evaporation", action="store_true",
                    help='the liner film evaporates ([evaporation] model = "lumped"): the split of the feed with it')
    ap.add_argument("--evaporation-set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="[evaporation] parameters, SI (mass_transfer_coefficient, molar_mass, boiling_point, "
                         "enthalpy)")
    ap.add_argument("--gas", choices=("fractions", "network"), default="fractions",
                    help='the land pressures: the pack file\'s pressure drops (default) or its gas network '
                         '([gas] model = "network")')
    ap.add_argument("--jumps", action="store_true",
                    help="also the films that more than double within a step, and the oil booked to them")
    args = ap.parse_args(argv)
    numerics = {"film": args.film}
    if args.max_step is not None:
        numerics["max_step_angle"] = math.radians(args.max_step)
    evaporation = None
    if args.evaporation or args.evaporation_set:
        evaporation = {"model": "lumped"}
        for item in args.evaporation_set:
            name, value = item.split("=", 1)
            evaporation[name] = float(value)
    gas = {"model": args.gas} if args.gas != "fractions" else None
    store_check, jumps = StoreCheck(), JumpLog()

    def check(sim):
        store_check(sim)
        if args.jumps:
            jumps(sim)

    per_rev = budget_run(args.cycles, args.load, check=check, numerics=numerics,
                         extra=args.per_revolution, evaporation=evaporation, gas=gas, split=True)
    if evaporation is not None or gas is not None:
        _print_split(per_rev, args.per_revolution, evaporation, args.gas)
    elif args.per_revolution:
        print("revolution  consumed  drained  E_fric  under_rings  (mm3, J)")
        for i, r in enumerate(per_rev, start=1):
            print(f"{i:4d} {r[1] * 1e9:9.4f} {r[2] * 1e9:8.3f} {r[4]:8.1f} {r[5] * 1e9:8.2f}")
    else:
        last = 0.0
        print("revolutions  injected  consumed  drained  change_in_model  (mm3, per two revolutions)")
        for i in range(1, per_rev.shape[0], 2):
            p = per_rev[i - 1:i + 1]
            change = p[-1, 3] - (per_rev[i - 2, 3] if i >= 2 else last)
            print(f"{i:4d}-{i + 1:<4d} {p[:, 0].sum() * 1e9:9.2f} {p[:, 1].sum() * 1e9:9.3f}"
                  f" {p[:, 2].sum() * 1e9:9.2f} {change * 1e9:10.2f}")
    if gas is not None:
        g = store_check.sim.gas_outputs()
        print(f"gas network at the end: blow-by of the last revolution {g['m_blowby_cycle'] * 1e3:.4f} g, "
              f"cumulative {g['m_blowby'] * 1e3:.3f} g, reverse through the top gap {g['m_reverse_top'] * 1e3:.3f} g,"
              f" mass_error {g['mass_error']:.2e}")
    if not args.per_revolution:
        _print_periodic(per_rev)
    w = store_check.worst
    if args.jumps:
        print(jumps.summary(math.pi * store_check.sim.model.geometry.bore))
    print(f"checked at every {store_check.every}th of {w['step']} steps: the store under the rings at most "
          f"{1.0 + w['over']:.4f} times the films' full-film capacity, the smallest store of a ring "
          f"{w['under_min']:.2e} m3/m; the budget error at most {w['budget']:.2e} m3 (every step); the films' "
          f"solutions held at most {w['short'] * 1e9:.2f} mm3 beyond the store (all rings)")
    return 0


def _print_periodic(per_rev: np.ndarray, periods: int = 5) -> None:
    """Where the periodic state starts, and the split of the feed over the last ``periods`` feed periods
    (smallest-largest per period: mm³, share of the feed, g/kWh of the engine's shaft work)."""
    rho = load_model(MODELS / "4t50mex_pack4.toml").oil.density
    start = periodic_from(per_rev)
    print("periodic (|change in the model| < 1 % of the feed per feed period, to the end):",
          f"from revolution {start}" if start is not None else "not reached")
    n = per_rev.shape[0] // 2
    if n < periods:
        return
    p = per_rev[:2 * n].reshape(n, 2, per_rev.shape[1])[-periods:]
    fed, change = (a[-periods:] for a in period_changes(per_rev))
    kwh = p[:, :, -1].sum(axis=1) / 3.6e6
    first = 2 * (n - periods) + 1
    print(f"split of the feed, revolutions {first}-{2 * n}, per two revolutions (smallest-largest):")
    columns = (("fed", fed), ("thrown off (V_consumed)", p[:, :, 1].sum(axis=1)),
               ("evaporated (V_evaporated)", p[:, :, -2].sum(axis=1)), ("drained (V_drained)", p[:, :, 2].sum(axis=1)),
               ("change in the model", change))
    for name, v in columns:
        share, g = v / fed * 100.0, rho * v * 1e3 / kwh
        print(f"  {name:26s} {v.min() * 1e9:10.4f} - {v.max() * 1e9:10.4f} mm3  "
              f"{share.min():8.4f} - {share.max():8.4f} %  {g.min():8.5f} - {g.max():8.5f} g/kWh")


def _print_split(per_rev: np.ndarray, per_revolution: bool, evaporation: dict | None, gas: str) -> int:
    """The feed per two revolutions (a feed period) by destination, mm³ and g/kWh of shaft work."""
    rho = load_model(MODELS / "4t50mex_pack4.toml").oil.density
    print(f"gas: {gas}; evaporation:", ", ".join(f"{k} = {v}" for k, v in (evaporation or {"model": "off"}).items()))
    if per_revolution:
        print("revolution  consumed  evaporated  drained  (mm3)")
        for i, r in enumerate(per_rev, start=1):
            print(f"{i:4d} {r[1] * 1e9:9.4f} {r[-2] * 1e9:10.4f} {r[2] * 1e9:8.3f}")
        return 0
    print("revolutions  injected  thrown_off  evaporated  drained  change_in_model  (mm3, per two revolutions)"
          "   feed  thrown_off  evaporated  drained  (g/kWh)")
    for i in range(1, per_rev.shape[0], 2):
        p = per_rev[i - 1:i + 1]
        change = p[-1, 3] - (per_rev[i - 2, 3] if i >= 2 else 0.0)
        kwh = p[:, -1].sum() / 3.6e6
        fed, off, evap, drain = (p[:, j].sum() for j in (0, 1, -2, 2))
        g = [rho * v * 1e3 / kwh for v in (fed, off, evap, drain)]
        print(f"{i:4d}-{i + 1:<4d} {fed * 1e9:9.2f} {off * 1e9:10.3f} {evap * 1e9:10.3f} {drain * 1e9:9.2f}"
              f" {change * 1e9:10.2f}     {g[0]:7.4f} {g[1]:9.5f} {g[2]:10.5f} {g[3]:8.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
