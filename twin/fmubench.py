"""Benchmark of RingPack.fmu against direct PackSimulator calls (a benchmark, not a test).

Measures, for the same inputs and the same sub-steps:

* ``direct``: PackSimulator.step calls of one communication step (its compute);
* ``do_step``: fmpy ``fmi2SetReal`` of the inputs + ``fmi2DoStep``;
* ``exchange``: the above + ``fmi2GetReal``/``fmi2GetInteger``/``fmi2GetBoolean``
  of every output (one call per type), as a master does;
* instantiation: ``fmi2Instantiate`` .. ``fmi2ExitInitializationMode`` in this
  process and in a fresh process (numba cache warm, interpreter cold).

Overhead = FMU time - direct time, per communication step, in µs and in % of
the direct compute.  Usage: ``python -m twin.fmubench [--fmu build/fmus/RingPack.fmu]``.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["bench_fmu", "instantiation_time", "main"]

RPM = 123.0
P_SCAV = 2.5e5


def _inputs(k: int, h: float, omega: float) -> list[float]:
    theta = k * omega * h
    p_cyl = P_SCAV + 6.0e6 * (0.5 * (1.0 + math.cos(theta))) ** 8
    return [theta, omega, p_cyl, P_SCAV, 470.0, 390.0, 0.0]


def _extract(fmu: Path, directory: str):
    """Model description and unzip directory (extract once: overwriting a loaded .so crashes)."""
    from fmpy import extract, read_model_description

    return read_model_description(str(fmu)), extract(str(fmu), directory)


def _slave(md, directory: str):
    """A new FMU2Slave (fmpy's freeInstance also unloads the library, so one per instance)."""
    from fmpy.fmi2 import FMU2Slave

    return FMU2Slave(guid=md.guid, unzipDirectory=directory,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")


def instantiation_time(fmu: Path) -> dict[str, float]:
    """Seconds from fmi2Instantiate to the end of fmi2ExitInitializationMode, and of each part."""
    with tempfile.TemporaryDirectory() as tmp:
        slave = _slave(*_extract(fmu, tmp))
        t0 = time.perf_counter()
        slave.instantiate()
        t1 = time.perf_counter()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        t2 = time.perf_counter()
        slave.terminate()
        slave.freeInstance()
    return {"instantiate_s": t1 - t0, "initialize_s": t2 - t1, "total_s": t2 - t0}


def bench_fmu(fmu: Path, step_deg: float = 1.0, steps: int = 180, repeats: int = 3) -> dict:
    """Per-communication-step timings of the FMU and of direct solver calls (best of ``repeats``)."""
    from ringpack import PackInputs, PackSimulator, load_model

    from fmi_support.substep import substep_angles, substep_count

    omega = RPM * 2.0 * math.pi / 60.0
    h = math.radians(step_deg) / omega
    with tempfile.TemporaryDirectory() as tmp:
        md, directory = _extract(fmu, tmp)
        with open(Path(tmp) / "resources" / "fmu_build.json", encoding="utf-8") as fh:
            model = load_model(Path(tmp) / "resources" / json.load(fh)["model_file"])
        vr = {v.name: v.valueReference for v in md.modelVariables}
        vr_in = [vr[n] for n in ("crank_angle", "crank_speed", "p_cyl", "p_scav", "T_liner_top",
                                 "T_liner_bottom", "q_inj")]
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        vr_out = {t: [v.valueReference for v in outputs if v.type == t] for t in ("Real", "Integer", "Boolean")}
        n_sub = substep_count(omega, h, model.numerics.max_step_angle, model.numerics.max_step_time)
        best = {"direct": math.inf, "do_step": math.inf, "exchange": math.inf}
        for _ in range(repeats):
            sim = PackSimulator(model)
            t0 = time.perf_counter()
            for k in range(steps):
                u = _inputs(k, h, omega)
                angles, dt = substep_angles(u[0], omega, h, n_sub)
                for a in angles:
                    sim.step(PackInputs(a, *u[1:]), dt)
            best["direct"] = min(best["direct"], (time.perf_counter() - t0) / steps)
            for mode in ("do_step", "exchange"):
                slave = _slave(md, directory)
                slave.instantiate()
                slave.setupExperiment(startTime=0.0)
                slave.enterInitializationMode()
                slave.exitInitializationMode()
                t0 = time.perf_counter()
                for k in range(steps):
                    slave.setReal(vr_in, _inputs(k, h, omega))
                    slave.doStep(k * h, h)
                    if mode == "exchange":
                        slave.getReal(vr_out["Real"])
                        slave.getInteger(vr_out["Integer"])
                        slave.getBoolean(vr_out["Boolean"])
                best[mode] = min(best[mode], (time.perf_counter() - t0) / steps)
                slave.terminate()
                slave.freeInstance()
    direct = best["direct"]
    return {"step_deg": step_deg, "substeps": n_sub, "steps": steps, "outputs": len(outputs),
            "direct_us": direct * 1e6,
            **{f"{m}_us": best[m] * 1e6 for m in ("do_step", "exchange")},
            **{f"{m}_overhead_us": (best[m] - direct) * 1e6 for m in ("do_step", "exchange")},
            **{f"{m}_overhead_pct": 100.0 * (best[m] - direct) / direct for m in ("do_step", "exchange")}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m twin.fmubench", description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=Path(__file__).resolve().parents[1] / "build" / "fmus"
                        / "RingPack.fmu")
    parser.add_argument("--step-deg", type=float, default=1.0)
    parser.add_argument("--steps", type=int, default=180)
    parser.add_argument("--fresh", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.fresh:   # child process: instantiation with a cold interpreter
        print(json.dumps(instantiation_time(args.fmu)))
        return 0
    cold = json.loads(subprocess.run([sys.executable, "-m", "twin.fmubench", "--fmu", str(args.fmu), "--fresh"],
                                     capture_output=True, text=True, check=True).stdout.splitlines()[-1])
    result = {"fresh_process": cold, "same_process": instantiation_time(args.fmu),
              "stepping": bench_fmu(args.fmu, args.step_deg, args.steps)}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
