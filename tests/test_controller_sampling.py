"""Exact ZOH sampling with a fractional delay against the continuous step response and sysid's whole-sample form."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from controller.response import discrete_plant
from controller.sampling import zoh_with_delay
from sysid.model import PlantModel

FS = 5000.0


def _cont_step(ss, t):
    """Continuous unit-step response y(t) = C A^-1 (e^{A t} - I) B (A invertible), 0 for t < 0."""
    Ainv_B = np.linalg.solve(ss.A, ss.B)
    return np.array([0.0 if x <= 0 else float((ss.C @ (scipy.linalg.expm(ss.A * x) @ Ainv_B - Ainv_B))[0, 0]) for x in t])


@pytest.mark.parametrize("delay_s", [0.0, 0.37e-4, 2e-4, 3.3e-4])
def test_step_samples_equal_continuous_step_response(delay_s):
    plant = PlantModel.nominal().tau
    ss = plant.to_state_space()
    d = zoh_with_delay(ss, FS, delay_s)
    k = np.arange(60)
    x = np.zeros(d.A.shape[0])
    y = []
    for _ in k:
        y.append(float((d.C @ x)[0]))
        x = d.A @ x + d.B[:, 0]
    ref = _cont_step(ss, k / FS - delay_s)  # a held unit step is exactly a step: samples must match
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_whole_sample_delay_equals_sysid_to_discrete():
    base = PlantModel.nominal().tau
    import dataclasses

    plant = dataclasses.replace(base, delay_s=2 / FS)
    mine = discrete_plant(plant, FS)
    ref = plant.to_discrete(FS)
    f = np.array([1.0, 14.0, 22.0, 120.0, 1000.0])
    from controller.response import ss_response

    np.testing.assert_allclose(ss_response(mine, f), ss_response(ref, f), rtol=1e-10)
