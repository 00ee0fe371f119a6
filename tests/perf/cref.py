"""The C reference of one film evaluation (``film_eval.c``): build, load, sample states, evaluate.

:func:`build` compiles ``film_eval.c`` with the system's C compiler
(``-O2 -ffp-contract=off``: no fused multiply-add, as numba compiles without
fastmath) into a shared library, :class:`CReference` loads it with ctypes, and
:func:`sample_states` captures the film evaluations a pack really makes (every
ring's converged state of every step of a firing cycle), so that the C and
the numba evaluation can be compared on the same states, bit for bit
(``test_c_reference.py``) and for speed (``bench_eval.py``).
"""
from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).with_name("film_eval.c")
CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c11", "-D_DEFAULT_SOURCE")


def compiler() -> str | None:
    """The C compiler on PATH (cc or gcc), or None."""
    return shutil.which("cc") or shutil.which("gcc")


def build(directory: Path) -> Path:
    """Compile ``film_eval.c`` into ``directory`` (named by the source's hash); the library's path."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    digest = hashlib.sha1(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:12]
    lib = Path(directory) / f"libfilm_eval_{digest}.so"
    if not lib.exists():
        Path(directory).mkdir(parents=True, exist_ok=True)
        tmp = lib.with_suffix(".tmp.so")
        subprocess.run([cc, *CFLAGS, "-o", str(tmp), str(SOURCE), "-lm"], check=True, capture_output=True,
                       text=True)
        tmp.replace(lib)
    return lib


_D = ctypes.POINTER(ctypes.c_double)
_L = ctypes.POINTER(ctypes.c_long)


def _ptr(a: np.ndarray, kind=_D):
    assert a.flags.c_contiguous
    return a.ctypes.data_as(kind)


class CReference:
    """ctypes front of the built library; keeps the contact tables it was given alive."""

    def __init__(self, library: Path):
        from ringpack import contact

        self.lib = ctypes.CDLL(str(library))
        self.lib.film_evaluate.restype = None
        self.lib.film_evaluate.argtypes = [ctypes.c_double, ctypes.c_int, ctypes.c_double, ctypes.c_double, _D, _D,
                                           _D, ctypes.c_long, _D, _D, _D]
        self.lib.film_evaluate_many.restype = None
        self.lib.film_evaluate_many.argtypes = [ctypes.c_long, _D, _L, _D, _L, _D, _D, _D, ctypes.c_long, _D,
                                                ctypes.c_long, _D, _D]
        self.lib.cg_dump.argtypes = [ctypes.c_char_p]
        self._tables = (np.ascontiguousarray(contact._LN_F52), np.ascontiguousarray(contact._DLN_F52))
        self.lib.film_set_tables(_ptr(self._tables[0]), _ptr(self._tables[1]),
                                 ctypes.c_long(self._tables[0].size))

    def evaluate(self, h0, mode, q_target, a_max, par, tx, tf, face, cum) -> np.ndarray:
        """One evaluation; fills ``face`` and ``cum`` as the numba kernel does; returns ``res``."""
        from ringpack.film import NRES

        res = np.empty(NRES)
        self.lib.film_evaluate(h0, mode, q_target, a_max, _ptr(par), _ptr(tx), _ptr(tf), tx.size, _ptr(face),
                               _ptr(cum), _ptr(res))
        return res

    def evaluate_many(self, s: "Samples") -> np.ndarray:
        """Every sample evaluated once (one C call); the results, one row per sample."""
        from ringpack.film import NRES

        res = np.empty((s.n, NRES))
        cum = np.empty((3, s.nx))
        self.lib.film_evaluate_many(s.n, _ptr(s.pars), _ptr(s.ring, _L), _ptr(s.h0), _ptr(s.mode, _L), _ptr(s.a_max),
                                    _ptr(s.tx), _ptr(s.tf), s.tx.size, _ptr(s.faces), s.faces[0].size, _ptr(cum),
                                    _ptr(res))
        return res


@dataclasses.dataclass
class Samples:
    """Film evaluations of a pack run: one row per ring and step (states as the kernels saw them)."""

    nx: int
    pars: np.ndarray     # (n, NPAR) kernel parameter vectors
    ring: np.ndarray     # (n,) ring index: which of ``faces`` (profile rows) to use
    h0: np.ndarray       # (n,) converged film [m]
    mode: np.ndarray     # (n,) film.MODE_* of the converged solution
    a_max: np.ndarray    # (n,) inlet for MODE_INLET / MODE_EMPTY [m]
    faces: np.ndarray    # (rings, NFACE, nx - 1) face arrays with the profile rows filled
    tx: np.ndarray
    tf: np.ndarray

    @property
    def n(self) -> int:
        return self.h0.size


def firing_pressure(theta: float) -> float:
    """The solver benchmark's synthetic firing cycle (:func:`ringpack.bench.firing_pressure`). [Pa]"""
    from ringpack.bench import firing_pressure as p

    return p(theta)


def sample_states(nx: int = 200, steps: int = 720, step_deg: float = 0.5, rpm: float = 96.7) -> Samples:
    """Every ring's converged film state of ``steps`` steps of the 4-ring pack under a firing cycle."""
    from ringpack.bench import DEFAULT_MODEL
    from ringpack.film import MODE_EMPTY, MODE_FLOODED, MODE_INLET, work_arrays
    from ringpack.model_io import load_model
    from ringpack.model_overrides import apply_overrides
    from ringpack.outputs import PackInputs
    from ringpack.pack import PackSimulator
    from ringpack.reynolds import L0, REV, XH0
    from ringpack.ring import O_AFRAC, O_COLLAPSED, O_H0, O_STARVED

    model = apply_overrides(load_model(DEFAULT_MODEL), {"nx": nx})
    sim = PackSimulator(model)
    omega = rpm * 2.0 * math.pi / 60.0
    dtheta = math.radians(step_deg)
    pars, ring, h0, mode, a_max = [], [], [], [], []
    for i in range(steps):
        theta = i * dtheta
        sim.advance(PackInputs(theta, omega, firing_pressure(theta), model.gas.p_scav, model.liner.T_top,
                               model.liner.T_bottom, 0.0), dtheta / omega)
        for k, kern in enumerate(sim._kernels):
            out = sim._outs[k]
            if out[O_COLLAPSED] > 0.5:
                continue
            par = kern.par.copy()
            width = par[L0] * ((1.0 - par[XH0]) if par[REV] > 0.5 else par[XH0])
            if out[O_STARVED] > 0.5:
                a = out[O_AFRAC] * width
                mode.append(MODE_EMPTY if out[O_AFRAC] >= 1.0 else MODE_INLET)
            else:
                a = 0.0
                mode.append(MODE_FLOODED)
            pars.append(par)
            ring.append(k)
            h0.append(out[O_H0])
            a_max.append(a)
    ks = sim._kernels
    faces = np.stack([work_arrays(nx, k.par, k.tx, k.tf)[0] for k in ks])
    return Samples(nx, np.array(pars), np.array(ring, dtype=np.int64), np.array(h0), np.array(mode, dtype=np.int64),
                   np.array(a_max), faces, np.ascontiguousarray(ks[0].tx), np.ascontiguousarray(ks[0].tf))
