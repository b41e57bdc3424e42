"""The rejection search's fast path (objective on the band first, grid margins and stability only for the
designs it reaches, batched eigenvalues) gives exactly the design of the reference path
(``search_design_reference``: every grid design evaluated by ``LoopSearch.evaluate`` and checked one by
one, as the search did before)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import datasets
from controller import TuningOptions
from controller.rejection import (
    _params,
    search_design,
    search_design_reference,
)
from controller.loop import _closed_A
from controller.tuning import rejection_search_inputs
from sysid.model import PlantModel

FS = 5000.0


@pytest.fixture(autouse=True)
def _one_blas_thread():
    from sysid.identify import single_thread_blas

    with single_thread_blas():
        yield


def _stable_one_by_one(ls, p):
    ss = ls.controller_ss(p.kp, p.ki, p.g, p.omega_c, p.zeta_c)
    return all(bool(np.all(np.abs(np.linalg.eigvals(_closed_A(G, ss))) < 1.0)) for G in ls.G)


def _setup(plant, dof: str, o: TuningOptions):
    """The loop search and the search arguments tune()'s rejection strategy runs on."""
    rs = rejection_search_inputs(plant, dof, o, fs_hz=FS, delay_samples=1, method="tustin")
    return rs.ls, rs.search_args


def _plants():
    yield "nominal tau", PlantModel.nominal().tau, "tau"
    info = {d.name: d for d in datasets.list()}
    if "push_stabilized" in info and datasets.path("push_stabilized").is_file():
        truth = PlantModel.from_dict(datasets.load("push_stabilized").truth["plant_model"])
        yield "shipped rig truth phi", truth.phi, "phi"


@pytest.mark.parametrize("label, plant, dof", list(_plants()), ids=lambda v: v if isinstance(v, str) else "")
def test_fast_search_chooses_exactly_the_reference_design(label, plant, dof):
    o = TuningOptions()
    ls, args = _setup(plant, dof, o)
    fast, n_fast = search_design(ls, *args, block=64)  # small blocks: several of them are walked
    ref, n_ref = search_design_reference(ls, *args)
    assert n_fast == n_ref == 12600
    assert fast is not None and fast == ref  # gains, grid coordinates, cost and grid modulus margin, bit for bit


def test_band_cost_and_margin_check_equal_evaluate_element_for_element():
    o = TuningOptions()
    plant = PlantModel.nominal().tau
    ls, (k, p_gains, nus, zetas, rhos, f_is, _) = _setup(plant, "tau", o)
    rng = np.random.default_rng(5)
    for f_t, (kp, f_res) in p_gains.items():
        wc, zc = 2 * math.pi * f_res * nus[1], zetas[1]
        cost, mm, _ = ls.evaluate(kp, wc, zc, rhos, f_is, k)
        band = ls.band_cost(kp, wc, zc, rhos, f_is, k)
        ok = np.isfinite(cost)
        assert ok.any() and (~ok).any()
        np.testing.assert_array_equal(band[ok], cost[ok])
        i = rng.integers(0, rhos.size, 50)
        j = rng.integers(0, f_is.size, 50)
        ok_c, mm_c = ls.margin_check(kp, wc, zc, rhos[i], f_is[j], k)
        np.testing.assert_array_equal(ok_c, ok[i, j])
        np.testing.assert_array_equal(mm_c, mm[i, j])


def test_batched_stability_equals_one_by_one():
    o = TuningOptions()
    plant = PlantModel.nominal().tau
    ls, (k, p_gains, nus, zetas, rhos, f_is, _) = _setup(plant, "tau", o)
    kp, f_res = p_gains[200.0]
    ps = [_params(kp, k, 2 * math.pi * f_res * nu, zc, rho, 14.0) for nu in nus for zc in zetas for rho in rhos[::3]]
    one = np.array([_stable_one_by_one(ls, p) for p in ps])
    assert one.any() and (~one).any()
    np.testing.assert_array_equal(ls.stable_many(ps), one)
