"""The C reference of one film evaluation gives the numba kernel's results to the last bit.

``film_eval.c`` is an independent implementation of :func:`ringpack.film.evaluate`
(the C bound of docs/benchmarks.md): the same arithmetic in the same order,
compiled with ``-ffp-contract=off``. Its results equal the kernel's bit for bit
on states the 4-ring pack really meets over a firing cycle (flooded, starved,
ruptured, in asperity contact) and on hand-made states of the other conditions
(half-Sommerfeld, open-end, smooth surfaces, a tabulated profile, the empty
film), so the benchmark compares two implementations of one computation.
Needs a C compiler (CI installs gcc); built in a temporary folder.
"""
from __future__ import annotations

import numpy as np
import pytest

import cref
from ringpack.film import MODE_EMPTY, MODE_FLOODED, MODE_INLET, evaluate, make_par, work_arrays
from ringpack.profile import BarrelProfile, TabulatedProfile
from ringpack.reynolds import H_CEIL, H_FLOOR

pytestmark = pytest.mark.skipif(cref.compiler() is None, reason="needs a C compiler (cc or gcc)")


@pytest.fixture(scope="module")
def c_ref(tmp_path_factory):
    return cref.CReference(cref.build(tmp_path_factory.mktemp("cref")))


def _bits(a):
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def _both(c_ref, h0, mode, q_target, a_max, par, tx, tf, nx):
    """(numba res, C res) and whether the face and cumulative arrays agree too."""
    face_n, cum_n, res_n = work_arrays(nx, par, tx, tf)
    face_c, cum_c = face_n.copy(), cum_n.copy()
    evaluate(h0, mode, q_target, a_max, par, tx, tf, face_n, cum_n, res_n)
    res_c = c_ref.evaluate(h0, mode, q_target, a_max, par, tx, tf, face_c, cum_c)
    same_arrays = np.array_equal(_bits(face_n), _bits(face_c)) and np.array_equal(_bits(cum_n), _bits(cum_c))
    return res_n, res_c, same_arrays


def test_pack_states_of_a_firing_cycle_are_bit_identical(c_ref):
    samples = cref.sample_states(nx=100, steps=240, step_deg=1.5)  # a whole revolution at the twin's nx
    assert samples.n > 800
    # the sample covers what the pack meets: starved, flooded, in contact
    assert {MODE_FLOODED, MODE_INLET} <= set(samples.mode.tolist())
    res_c = c_ref.evaluate_many(samples)
    face, cum, res = work_arrays(samples.nx, samples.pars[0], samples.tx, samples.tf)
    res_n = np.empty_like(res_c)
    for i in range(samples.n):
        evaluate(samples.h0[i], int(samples.mode[i]), 0.0, samples.a_max[i], samples.pars[i], samples.tx,
                 samples.tf, samples.faces[samples.ring[i]].copy(), cum, res)
        res_n[i] = res
    assert np.any(res_n[:, 9] > 0.0) and np.any(res_n[:, 7] == 1)   # asperity load, ruptured films
    differ = np.flatnonzero(np.any(_bits(res_n) != _bits(res_c), axis=1))
    assert differ.size == 0, f"{differ.size} of {samples.n} states differ, first {differ[:5]}"


BARREL = BarrelProfile(width=3e-3, radius=0.1, xh0=0.4)
TABLE = TabulatedProfile(np.array([0.0, 0.5e-3, 1.5e-3, 2.5e-3, 3e-3]), np.array([9e-6, 2e-6, 0.0, 3e-6, 12e-6]))


@pytest.mark.parametrize("profile", [BARREL, TABLE], ids=["barrel", "table"])
@pytest.mark.parametrize("cavitation", ["reynolds", "half-sommerfeld", "open-end"])
@pytest.mark.parametrize("rough", [False, True], ids=["smooth", "rough"])
@pytest.mark.parametrize("mode", [MODE_FLOODED, MODE_INLET, MODE_EMPTY], ids=["flooded", "inlet", "empty"])
def test_conditions_beyond_the_pack_are_bit_identical(c_ref, profile, cavitation, rough, mode):
    nx = 60
    sigma = 0.7e-6 if rough else 0.0
    for h0, u, p_lead, p_trail, sv in ((2e-6, 4.0, 3e5, 1e5, 0.0), (0.6e-6, 1.5, 1e5, 4e5, -2e-4),
                                      (-0.5e-6, 0.3, 2e5, 2e5, 1e-4), (8e-6, 9.0, 6e6, 2e5, 3e-3)):
        if h0 <= 0.0 and not rough:
            continue
        par, tx, tf = make_par(profile, u, 0.02, p_lead, p_trail, p_trail, 0.3e5, cavitation, nx,
                               squeeze_v0=sv, squeeze_v1=-0.5 * sv / 2e-6, sigma=sigma, variance_ratio=0.3 * rough,
                               flow_factors=rough, e_composite=1.3e11 if rough else 0.0)
        par[H_FLOOR], par[H_CEIL] = -3 * sigma, 2e-4
        res_n, res_c, same_arrays = _both(c_ref, h0, mode, 1e-6, 0.35 * 3e-3, par, tx, tf, nx)
        assert same_arrays, (h0, u)
        assert np.array_equal(_bits(res_n), _bits(res_c)), (h0, u, res_n, res_c)
