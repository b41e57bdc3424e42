"""C header export: its constants. (Compiled and stepped against the definition of the control law in
tests/test_stabilizer_law.py.)"""

from __future__ import annotations

from controller import ControllerConfig, DofControllerParams
from controller.export import c_header

TAU = DofControllerParams(kp=1.127e5, ki=3.54e6, g=4.73e10, omega_c=754.0, zeta_c=0.5)
PHI = DofControllerParams(kp=112.7, ki=3540.0, g=4.73e7, omega_c=754.0, zeta_c=0.5)


def test_header_contains_limits_and_sample_time():
    h = c_header(ControllerConfig(tau=TAU, phi=PHI))
    assert "#define ESU_CTRL_DT 0.0002" in h and "#define ESU_CTRL_F_PEAK_N 35.0" in h
    assert "static const double ESU_CTRL_A[2][3][3]" in h and "ESU_CTRL_F_RMS_N 20.0" in h
