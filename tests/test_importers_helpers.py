"""Fixture builders shared by the importer tests (no tests here).

Each builder writes a small source file of one kind from known SI truth, in non-SI units, so the
tests can compare what the importer converts against the truth.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any, Mapping

import numpy as np

FS_HZ = 5000.0
ROBOT_HZ = 500.0

#: SI factor of the units the fixtures write (independent of the importer's table).
MM, UM, MA, DEG, MS = 1e-3, 1e-6, 1e-3, np.pi / 180.0, 1e-3


def stabilizer_truth(n: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    """Random stabilizer signals in SI units, sampled at :data:`FS_HZ` from t = 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS_HZ
    out = {"t": t}
    for name, scale in (("x_l", 1e-4), ("x_r", 1e-4), ("i_des_l", 0.5), ("i_des_r", 0.5),
                        ("i_meas_l", 0.5), ("i_meas_r", 0.5), ("exc_l", 0.1), ("exc_r", 0.1)):
        out[name] = scale * rng.standard_normal(n)
    out["tau_d"] = np.full(n, 1e-5)
    out["phi_d"] = np.full(n, -2e-4)
    out["counter"] = np.arange(100, 100 + n).astype(float)
    out["mode"] = np.full(n, 2.0)
    return out


def robot_truth(n: int = 40, seed: int = 1, t0: float = 1234.5) -> dict[str, np.ndarray]:
    """Random robot states in SI: controller time from ``t0`` [s] at :data:`ROBOT_HZ`, q [rad], pose [m, rad]."""
    rng = np.random.default_rng(seed)
    out = {"controller_time": t0 + np.arange(n) / ROBOT_HZ}
    for k in range(6):
        out[f"q_{k}"] = rng.uniform(-3.0, 3.0, n)
        out[f"tcp_pose_{k}"] = rng.uniform(-1.0, 1.0, n)
    return out


def write_text_table(path: Path, columns: Mapping[str, np.ndarray], sep: str = ",") -> Path:
    """Write columns as a delimited text table with ``repr`` floats (exact round trip)."""
    names = list(columns)
    n = len(next(iter(columns.values())))
    lines = [sep.join(names)]
    for i in range(n):
        lines.append(sep.join(repr(float(columns[c][i])) for c in names))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _struct_array(records: list[dict[str, Any]]) -> np.ndarray:
    """A 1xK MATLAB struct array for scipy.io.savemat."""
    keys = list(records[0])
    arr = np.empty((1, len(records)), dtype=[(k, object) for k in keys])
    for j, rec in enumerate(records):
        for k in keys:
            arr[0, j][k] = rec[k]
    return arr


def dspace_measurement(stab: Mapping[str, np.ndarray], robot_n: int = 0) -> dict[str, Any]:
    """A ControlDesk measurement struct: X = time bases, Y = signals (mm, um, mA, deg), Capture."""
    t = stab["t"]
    xs = [{"Name": "Time", "Type": "Time", "Data": t[None, :], "Unit": "s"}]
    ys = [
        {"Name": "Model Root/Sensors/x_l", "Type": "Signal", "Data": (stab["x_l"] / MM)[None, :], "Unit": "mm",
         "XIndex": 1.0, "Raster": "Task 1"},
        {"Name": "Model Root/Sensors/x_r", "Type": "Signal", "Data": (stab["x_r"] / UM)[None, :], "Unit": "µm",
         "XIndex": 1.0, "Raster": "Task 1"},
        {"Name": "Model Root/Drive/i_des_l", "Type": "Signal", "Data": (stab["i_des_l"] / MA)[None, :], "Unit": "mA",
         "XIndex": 1.0, "Raster": "Task 1"},
        {"Name": "Model Root/Drive/i_des_r", "Type": "Signal", "Data": (stab["i_des_r"] / MA)[None, :], "Unit": "mA",
         "XIndex": 1.0, "Raster": "Task 1"},
        {"Name": "Model Root/Setpoint/phi_d", "Type": "Signal", "Data": (stab["phi_d"] / DEG)[None, :], "Unit": "deg",
         "XIndex": 1.0, "Raster": "Task 1"},
        {"Name": "Model Root/Diag/temperature", "Type": "Signal", "Data": np.full((1, t.size), 25.0), "Unit": "degC",
         "XIndex": 1.0, "Raster": "Task 1"},
    ]
    return {
        "X": xs,
        "Y": ys,
        "Description": {"General": {"DateTime": "12-Dec-2026 10:00:00"}},
        "Capture": {"SamplingPeriod": 1.0 / FS_HZ, "Downsampling": 1.0, "NumSamples": float(t.size)},
        "RTProgram": {"Name": "esu_ctrl.sdf"},
    }


def write_dspace_mat_v5(path: Path, meas: Mapping[str, Any], name: str = "exp_001") -> Path:
    """Write a measurement struct as MAT v5 with scipy (struct arrays for X and Y)."""
    import scipy.io

    data = {k: (_struct_array(v) if isinstance(v, list) else v) for k, v in meas.items()}
    scipy.io.savemat(str(path), {name: data}, format="5")
    return path


def _h5_write(parent: Any, key: str, value: Any, refs: Any) -> Any:
    """Write ``value`` the way MATLAB v7.3 does (column-major data, char as uint16, struct arrays by reference)."""
    if isinstance(value, str):
        if not value:
            ds = parent.create_dataset(key, data=np.zeros(2, dtype=np.uint64))
            ds.attrs["MATLAB_class"] = np.bytes_("char")
            ds.attrs["MATLAB_empty"] = np.uint8(1)
            return ds
        ds = parent.create_dataset(key, data=np.array([[ord(c)] for c in value], dtype=np.uint16))
        ds.attrs["MATLAB_class"] = np.bytes_("char")
        return ds
    if isinstance(value, dict):
        grp = parent.create_group(key)
        grp.attrs["MATLAB_class"] = np.bytes_("struct")
        for k, v in value.items():
            _h5_write(grp, k, v, refs)
        return grp
    if isinstance(value, list) and not isinstance(value[0], dict):  # 1xK cell array of references
        import h5py

        targets = [_h5_write(refs, f"r{len(refs)}", v, refs).ref for v in value]
        ds = parent.create_dataset(key, data=np.array(targets, dtype=h5py.ref_dtype).reshape(len(value), 1))
        ds.attrs["MATLAB_class"] = np.bytes_("cell")
        return ds
    if isinstance(value, list):  # 1xK struct array: per field a Kx1 dataset of references
        grp = parent.create_group(key)
        grp.attrs["MATLAB_class"] = np.bytes_("struct")
        import h5py

        for field in value[0]:
            targets = []
            for rec in value:
                name = f"r{len(refs)}"
                targets.append(_h5_write(refs, name, rec[field], refs).ref)
            grp.create_dataset(field, data=np.array(targets, dtype=h5py.ref_dtype).reshape(len(value), 1))
        return grp
    arr = np.atleast_2d(np.asarray(value, dtype=float))
    ds = parent.create_dataset(key, data=arr.T)  # MATLAB (1, N) -> HDF5 (N, 1)
    ds.attrs["MATLAB_class"] = np.bytes_("double")
    return ds


def write_dspace_mat_v73(path: Path, meas: Mapping[str, Any], name: str = "exp_001") -> Path:
    """Write a measurement struct as MAT v7.3 (HDF5 with MATLAB's 512-byte header) with h5py."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        refs = f.create_group("#refs#")
        _h5_write(f, name, dict(meas), refs)
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Sat Dec 12 10:00:00 2026 HDF5 schema 1.00 ."
    header = text.ljust(116, b" ") + b" " * 8 + b"\x00\x02" + b"IM"
    with open(path, "r+b") as fh:
        fh.write(header)
    return path


MDF_START = _dt.datetime(2026, 12, 12, 10, 0, 0, 123456, tzinfo=_dt.timezone.utc)
MDF_START_NS = 1797069600123456000


def write_mdf4(path: Path, stab: Mapping[str, np.ndarray], robot: Mapping[str, np.ndarray] | None,
               robot_offset_s: float = 0.01) -> Path:
    """Write stabilizer (group 0, 5 kHz) and robot (group 1, 500 Hz) signals in mm/um/mA/deg with asammdf."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.header.start_time = MDF_START
    t = stab["t"]
    mdf.append([
        Signal(stab["x_l"] / MM, t, name="x_l", unit="mm"),
        Signal(stab["x_r"] / UM, t, name="x_r", unit="um"),
        Signal(stab["i_meas_l"] / MA, t, name="i_meas_l", unit="mA"),
        Signal(stab["i_meas_r"] / MA, t, name="i_meas_r", unit="mA"),
        Signal(stab["mode"].astype(np.uint8), t, name="mode", unit=""),
        Signal(stab["counter"].astype(np.uint32), t, name="counter", unit=""),
    ], comment="stabilizer")
    if robot is not None:
        n = robot["q_0"].size
        tr = robot_offset_s + np.arange(n) / ROBOT_HZ
        sigs = [Signal(robot[f"q_{k}"] / DEG, tr, name=f"q_{k}", unit="deg") for k in range(6)]
        sigs += [Signal(robot[f"tcp_pose_{k}"] / MM, tr, name=f"tcp_pose_{k}", unit="mm") for k in range(3)]
        sigs += [Signal(robot[f"tcp_pose_{k}"], tr, name=f"tcp_pose_{k}", unit="rad") for k in range(3, 6)]
        mdf.append(sigs, comment="robot")
    mdf.save(str(path), overwrite=True)
    mdf.close()
    return path


def crash_reader(path: object) -> None:
    """Die like a C library reading a damaged file does (for the isolation test)."""
    import os
    import signal

    os.kill(os.getpid(), signal.SIGSEGV)


def failing_reader(path: object) -> None:
    """Raise an importer error in the child (for the isolation test)."""
    from logging_io.importers import UnknownUnitError

    raise UnknownUnitError(f"no unit in {path}")
