"""The thesis's P3 case with both films: the oil lost in 3 revolutions, % of the initial oil.

One ring (``models/large_bore_p3.toml``), 3 revolutions from TDC, no further supply, 0.5° steps
(:func:`ringpack.simulate`), without the gas load and with the artificial combustion trace of the
P3 study (``[pressure.p3-combustion]`` of ``models/studies/p3-transport.toml``, the gas below the ring
2/3 of it, at least the model's scavenge pressure, as the study builds it). Three films: the
quasi-steady one as the studies run it (``thesis_mode``), the same outside ``thesis_mode``, and the
film that carries its content (``[numerics] film = "mass_conserving"``; it refuses ``thesis_mode``).
docs/physics.md ("The gas in the cavities") quotes the table; a measurement, not a test::

    .venv/bin/python tests/soak/p3_films.py [--rpm 40 100] [--load none combustion]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from ringpack import load_model, simulate  # noqa: E402
from twin.studies.points import _gas  # noqa: E402
from twin.studies.spec import load_study  # noqa: E402

FILMS = (("quasi-steady, thesis_mode (the studies')", {}),
         ("quasi-steady, thesis_mode off", {"thesis_mode": False}),
         ("carries its content", {"thesis_mode": False, "film": "mass_conserving"}))


def oil_lost(model, rpm: float, load: str) -> float:
    """Oil consumed and drained over 3 revolutions, % of the oil in the model at the start."""
    study = load_study("p3-transport")
    p_cyl, _, p_below = _gas(study.cases["load"][load], study.pressures, model)   # as the study builds them
    r = simulate(model, 3.0, rpm, step_deg=0.5, inject=False, pressure=p_cyl, pressure_below=p_below)
    pk = r.pack
    start = pk["V_liner"][0] + pk["V_under_rings"][0] + pk["V_consumed"][0] + pk["V_drained"][0]
    return 100.0 * (pk["V_consumed"][-1] + pk["V_drained"][-1]) / start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rpm", type=float, nargs="+", default=[40.0, 100.0])
    ap.add_argument("--load", nargs="+", choices=("none", "combustion"), default=["none", "combustion"])
    args = ap.parse_args(argv)
    base = load_model(REPO / "models" / "large_bore_p3.toml")
    for load in args.load:
        for label, numerics in FILMS:
            model = dataclasses.replace(base, numerics=dataclasses.replace(base.numerics, **numerics))
            lost = " / ".join(f"{oil_lost(model, rpm, load):.2f}" for rpm in args.rpm)
            print(f"{load:10s} {label:42s} oil lost at {' / '.join(f'{r:g}' for r in args.rpm)} rpm: {lost} %",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
