"""``esu identify LOG [LOG ...] -o model.json [--report DIR] [--json]``: identify both DOF of the plant."""

from __future__ import annotations

import argparse
from pathlib import Path

from esu.core.dofs import DOFS
from esu.cli._options import DURATION_S, F_HZ, MAX_DURATION_S, ROBOT_PAIRS, number, output_dir, output_file

__all__ = ["add_arguments", "cli_wording", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", metavar="LOG", help="identification log(s) (MCAP)")
    parser.add_argument("-o", "--output", metavar="MODEL.json", type=output_file("-o"), help="write the identified PlantModel here "
                        "(from the first log; the others are reported per log)")
    parser.add_argument("--report", metavar="DIR", type=output_dir("--report"), help="write report.html (modes, Bode/coherence/stabilization/"
                        "validation figures), the PNGs and a Markdown summary report.md here")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--band", nargs=2, type=F_HZ, default=(4.0, 60.0), metavar=("LO_HZ", "HI_HZ"),
                        help="fit band [Hz] (default 4 60)")
    parser.add_argument("--max-pairs", type=ROBOT_PAIRS, default=2, help="largest number of robot pole-zero pairs tried")
    parser.add_argument("--pairs", type=ROBOT_PAIRS, default=None, help="fix the number of robot pole-zero pairs")
    parser.add_argument("--estimator", default="auto",
                        choices=["auto", "periodic", "lpm", "H1", "H2", "Hv", "two-stage", "indirect"],
                        help="FRF estimator (auto: periodic when the excitation is periodic, described or detected "
                        "on the measured excitation; indirect/two-stage in closed loop; else lpm, the local "
                        "polynomial method for any excitation; H1/H2/Hv: Welch, for comparison)")
    parser.add_argument("--periods", type=number(int, 1, 10**6), default=None, metavar="N",
                        help="the identification run holds N whole excitation periods (for a log without an "
                        "excitation description whose period is not detected)")
    parser.add_argument("--input", "--input-channel", dest="input_channel", metavar="COLUMN",
                        help="identify one input -> one output instead of both DOF: the input column of the "
                        "stabilizer channel (e.g. i_des_l); needs --output-channel")
    parser.add_argument("--output-channel", metavar="COLUMN",
                        help="the output column for --input (e.g. x_l); -o/--output stays the model file")
    parser.add_argument("--excitation-channel", metavar="COLUMN",
                        help="with --input: the column holding the injected excitation, on which the period is "
                        "detected (default: the input column)")
    parser.add_argument("--current", default="i_des", choices=["i_des", "i_meas"], help="current used as input")
    parser.add_argument("--settle", type=number(float, 0, MAX_DURATION_S, unit="s", also=("auto",)), default=5.0, metavar="S|auto",
                        help="seconds of leading data dropped as transient (default 5); 'auto' drops only the "
                        "leading excitation periods that still carry a transient")
    parser.add_argument("--window", type=DURATION_S, default=None, metavar="S",
                        help="also identify in consecutive windows of S seconds and report how the modes move")


def run(args: argparse.Namespace) -> int:
    from sysid.errors import SysidError

    try:
        if args.input_channel or args.output_channel:
            return _run_siso(args)
        if args.excitation_channel:
            raise SysidError("--excitation-channel applies with --input/--output-channel; the two-DOF identification "
                             "reads the excitation from exc_l/exc_r (map a source column there: esu convert --map "
                             "exc_l=COLUMN)")
        return _run_plant(args)
    except SysidError as exc:
        raise type(exc)(cli_wording(str(exc))) from exc


#: library parameter names in error messages -> the options of esu identify
_CLI_WORDS = (
    (r"\bn_periods=N\b", "--periods N"),
    (r"\bestimator='([\w-]+)'", r"--estimator \1"),
    (r"\bestimator=", "--estimator "),
    (r"\bband_hz\b", "--band"),
    (r"\(n_pairs=\)", "(--pairs N)"),
    (r"\bn_pairs=", "--pairs "),
    (r"\bsettle_s\b", "--settle"),
    (r"\bmax_pairs\b", "--max-pairs"),
    (r"\bresolution_hz\b", "the resolution"),
    (r"\binput=\.\.\.", "--input COLUMN"),
    (r"\boutput=\.\.\.", "--output-channel COLUMN"),
)


def cli_wording(message: str) -> str:
    """A library error message in the words of ``esu identify`` (its options instead of parameter names)."""
    import re

    for pattern, repl in _CLI_WORDS:
        message = re.sub(pattern, repl, message)
    return message


def _run_siso(args: argparse.Namespace) -> int:
    """``--input COL --output-channel COL``: one input -> one output per log."""
    import warnings

    from esu.cli._common import print_json, progress
    from esu.core.rigconfig import rig_config
    from logging_io import read_log
    from sysid.api import identify
    from sysid.errors import SysidError, SysidWarning
    from sysid.plant_id import dof_summary, ident_rows

    if not (args.input_channel and args.output_channel):
        raise SysidError(f"one input -> one output needs both --input and --output-channel; found "
                         f"--input {args.input_channel!r}, --output-channel {args.output_channel!r}")
    out_logs = []
    for k, path in enumerate(args.logs):
        progress(f"identify: reading {path}")
        log = read_log(path)
        frame = log.stabilizer
        fs = rig_config(log, error=SysidError).fs_hz
        try:
            rows = ident_rows(frame)
        except SysidError:
            rows = slice(0, len(frame))  # a foreign log converted without a mode: all of it
        part = frame.iloc[rows]
        cols = [c for c in (args.input_channel, args.output_channel, args.excitation_channel) if c]
        missing = [c for c in cols if c not in part.columns]
        if missing:
            raise SysidError(f"{path}: no column {', '.join(missing)} in the stabilizer channel; found "
                             f"{', '.join(map(str, part.columns))}")
        progress(f"identify: fitting {Path(path).name} ({args.input_channel} -> {args.output_channel})")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SysidWarning)
            idf = identify(part[args.input_channel].to_numpy(float), part[args.output_channel].to_numpy(float), fs,
                           excitation=None if not args.excitation_channel else
                           part[args.excitation_channel].to_numpy(float),
                           band_hz=tuple(args.band), n_pairs=args.pairs, max_pairs=args.max_pairs,
                           estimator=args.estimator, n_periods=args.periods, settle_s=args.settle,
                           return_identifier=True)
        for w in idf.warnings_:
            progress(f"identify: warning: {Path(path).name}: {w}")
        res = {"source": str(path), "input": args.input_channel, "output": args.output_channel, **dof_summary(idf)}
        out_logs.append(res)
        if k == 0 and args.output:
            Path(args.output).write_text(_dof_model_json(idf.model_, args.input_channel, args.output_channel))
            progress(f"identify: model written to {args.output}")
    out = dict(out_logs[0])
    if len(out_logs) > 1:
        out["logs"] = out_logs
    if args.json:
        print_json(out)
        return 0
    for r in out_logs:
        p = r["platform"]
        v = r["validation"]
        print(f"{r['source']}: {r['input']} -> {r['output']}, {r['estimator']} FRF {r['band_hz'][0]:.3g}-"
              f"{r['band_hz'][1]:.3g} Hz, {r['order']} pair(s), chi2/dof {r['reduced_chi2']:.2f}")
        print(f"  mode f {p['f_hz']:.4f} +- {p['f_hz_std']:.2g} Hz, zeta {p['zeta']:.5f} +- {p['zeta_std']:.2g}, "
              f"gain {p['gain']:.4g} +- {p['gain_std']:.2g}")
        for i, q in enumerate(r["robot_pairs"]):
            print(f"  pair {i}: pole {q['pole_f_hz']:.4f} +- {q['pole_f_hz_std']:.2g} Hz, zero {q['zero_f_hz']:.4f} "
                  f"+- {q['zero_f_hz_std']:.2g} Hz")
        print("  " + (f"NRMSE {v['nrmse_percent']:.2f} % on held-out data" if v else "no held-out validation"))
    return 0


def _dof_model_json(model, input_channel: str, output_channel: str) -> str:
    """JSON of a one-input one-output model (the per-DOF part of a PlantModel's JSON, with its channels)."""
    import json

    from sysid.model import SCHEMA_VERSION, PlantModel

    d = PlantModel(model, model).to_dict()["tau"]
    return json.dumps({"schema": "esu.DofModel", "schema_version": SCHEMA_VERSION, "input": input_channel,
                       "output": output_channel, **d}, indent=2)


def _run_plant(args: argparse.Namespace) -> int:
    """Both DOF per log (the ESU's own channels)."""
    import warnings

    from esu.cli._common import UsageError, print_json, progress, writing
    from logging_io import read_log
    from sysid.errors import SysidWarning
    from sysid.plant_id import identify_log, summary

    if not args.band[0] < args.band[1]:
        raise UsageError(f"--band: expected LO_HZ < HI_HZ; found {args.band[0]:g} {args.band[1]:g}")
    params = dict(band_hz=tuple(args.band), max_pairs=args.max_pairs, n_pairs=args.pairs, estimator=args.estimator,
                  current=args.current, settle_s=args.settle, n_periods=args.periods)
    results = []
    for path in args.logs:
        progress(f"identify: reading {path}")
        log = read_log(path)
        progress(f"identify: fitting {Path(path).name}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SysidWarning)  # collected in the result and printed below
            pid = identify_log(log, name=Path(path).name, **params)
        results.append((path, log, pid))
        for w in pid.warnings_:
            progress(f"identify: warning: {Path(path).name}: {w}")
    path0, _, pid0 = results[0]
    if args.output:
        with writing(args.output, "model file"):
            Path(args.output).write_text(pid0.model_.to_json(), encoding="utf-8")
        progress(f"identify: model written to {args.output}")
    if args.report:
        from sysid.report import write_report

        with writing(args.report, "identification report"):
            write_report(args.report, [(Path(p).name, pid) for p, _, pid in results])
        progress(f"identify: report written to {args.report}")
    out = dict(summary(pid0))
    out["source"] = str(path0)
    out["model"] = args.output
    if len(results) > 1:
        out["logs"] = [{"source": str(p), **summary(r)} for p, _, r in results]
        out["robot_pair_by_log"] = _pair_table(results)
    if args.window:
        out["windows"] = {Path(p).name: _windows(log, args.window, params) for p, log, _ in results}
    if args.json:
        print_json(out)
    else:
        _print_text(out, results)
    return 0


def _windows(log, window_s: float, params: dict) -> dict:
    """Per DOF the track table of :func:`sysid.windows.identify_windows` as records."""
    import warnings

    from esu.core.rigconfig import rig_config
    from sysid.errors import SysidError, SysidWarning
    from sysid.plant_id import dof_signals, excitation_for, ident_rows
    from sysid.windows import identify_windows, track_table

    rig = rig_config(log, error=SysidError)
    cfg = rig.extra
    frame = log.stabilizer.iloc[ident_rows(log.stabilizer)]
    sig = dof_signals(frame, d_m=rig.d_m, actuator_arm_m=rig.actuator_arm_m,
                      force_constant_n_per_a=rig.force_constant_n_per_a, current=params["current"])
    kw = {k: v for k, v in params.items() if k in ("band_hz", "max_pairs", "n_pairs", "estimator")}
    robot = None
    try:
        robot = log.robot
    except Exception:  # noqa: BLE001 - the robot channel is optional
        robot = None
    out = {}
    for dof in DOFS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SysidWarning)
            res = identify_windows(sig[f"u_{dof}"], sig[dof], rig.fs_hz, window_s=window_s,
                                   excitation=excitation_for(cfg.get("excitation"), dof), robot=robot, **kw)
        out[dof] = track_table(res).to_dict("records")
    return out


def _pair_table(results) -> list[dict]:
    rows = []
    for path, log, pid in results:
        cfg = log.config or {}
        for dof in DOFS:
            m = pid.model_.dof(dof)
            for i, r in enumerate(m.robot_pairs):
                rows.append({"source": Path(path).name, "scenario": cfg.get("scenario"), "dof": dof, "pair": i,
                             "pole_f_hz": r.pole_f_hz, "pole_f_hz_std": r.pole_f_hz_std,
                             "zero_f_hz": r.zero_f_hz, "zero_f_hz_std": r.zero_f_hz_std})
    return rows


def _print_text(out: dict, results) -> None:
    from sysid.figures import modes_table
    from sysid.plant_id import summary

    for path, _, pid in results:
        print(f"{path}:")
        print(modes_table({d: pid.model_.dof(d) for d in DOFS}))
        for dof in DOFS:
            s = summary(pid)[dof]
            v = s["validation"]
            fit = f"NRMSE {v['nrmse_percent']:.2f} % on held-out data" if v else "no held-out validation"
            print(f"  {dof}: {s['order']} robot pair(s), {s['estimator']} FRF {s['band_hz'][0]:.3g}-"
                  f"{s['band_hz'][1]:.3g} Hz, chi2/dof {s['reduced_chi2']:.2f}, {fit}")
        print()
