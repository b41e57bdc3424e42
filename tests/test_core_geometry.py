"""esu.core.geometry: eq. 2, its inverse and the allocation, against closed forms and each other."""

from __future__ import annotations

import numpy as np
import pytest

from esu.core import geometry as g
from esu.core.errors import EsuValueError


def test_eq2_closed_form_and_inverse():
    tau, phi = g.sensors_to_dof(np.array([1e-3, 2e-3]), np.array([-1e-3, 2e-3]), 0.06)
    np.testing.assert_allclose(tau, [0.0, 2e-3], atol=1e-18)
    np.testing.assert_allclose(phi, [2e-3 / 0.06, 0.0], atol=1e-18)
    xl, xr = g.dof_to_sensors(tau, phi, 0.06)
    np.testing.assert_allclose(np.c_[xl, xr], [[1e-3, -1e-3], [2e-3, 2e-3]], rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(g.sensor_matrix(0.06) @ g.sensor_matrix_inverse(0.06), np.eye(2), atol=1e-15)
    x = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_allclose(np.c_[g.sensors_to_dof(x[:, 0], x[:, 1], 0.05)], x @ g.sensor_matrix(0.05).T,
                               rtol=1e-14)


def test_allocation_and_currents():
    # 1 N of u_tau and 0.03 N m of u_phi with r_a = 0.03 m: F_l = 0.5 + 0.5 = 1 N, F_r = 0 N
    fl, fr = g.forces_from_dof(np.array([1.0]), np.array([0.03]), 0.03)
    np.testing.assert_allclose([fl[0], fr[0]], [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(g.allocation_matrix(0.03) @ g.allocation_matrix_inverse(0.03), np.eye(2), atol=1e-15)
    il, ir = g.dof_forces_to_currents(np.array([1.0]), np.array([0.03]), 0.03, (10.0, 8.0))
    np.testing.assert_allclose([il[0], ir[0]], [0.1, 0.0], atol=1e-16)
    ut, up = g.currents_to_dof_forces(il, ir, 0.03, (10.0, 8.0))
    np.testing.assert_allclose([ut[0], up[0]], [1.0, 0.03], rtol=1e-15)


def test_errors_name_the_value_and_use_the_callers_class():
    class E(EsuValueError):
        pass

    with pytest.raises(E, match="sensor spacing d_m must be a finite positive length"):
        g.sensors_to_dof([0.0], [0.0], -1.0, E)
    with pytest.raises(EsuValueError, match=r"x_l and x_r need the same shape; found \(2,\) and \(3,\)"):
        g.sensors_to_dof(np.zeros(2), np.zeros(3), 0.06)
    with pytest.raises(EsuValueError, match="force constants must be positive"):
        g.currents_to_dof_forces([1.0], [1.0], 0.03, (10.0, 0.0))
