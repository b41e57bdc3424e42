"""``esu replay``: predict the tool's tracking error by replaying a logged run."""

from __future__ import annotations

import argparse

from esu.cli._common import print_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="reference run (springs blocked) or stabilized run to replay (MCAP)")
    parser.add_argument("--model", required=True, help="plant model JSON (esu identify -o model.json)")
    parser.add_argument("--controller", required=True, help="controller JSON (esu tune -o controller.json)")
    parser.add_argument("--measured", help="a measured stabilized run of the same trajectory to compare with")
    parser.add_argument("--report", metavar="DIR", help="write report.html and the PNGs into DIR")
    parser.add_argument("--spec", help="spec JSON (replay.Spec); default: max true |e_tau| <= 20 µm, RMS force <= 20 N")
    parser.add_argument("--max-e-tau-um", type=float, help="override the spec's limit on max true |e_tau| [µm]")
    parser.add_argument("--sensor", help="sensor model JSON (replay.SensorModel, e.g. the sensor_model.json of an "
                        "earlier --report on a reference run); default: estimated from LOG")
    parser.add_argument("--sensor-delay-samples", type=int, help="sensor delay in samples (default: 0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor-noise draw (default 0)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from logging_io import read_log
    from replay.disturbance import disturbance_from_log
    from replay.files import load_controller, load_model, load_sensor, load_spec
    from replay.metrics import Spec
    from replay.predict import predict
    from replay.report import RunResult, verdict_text, write_report
    from replay.validation import validate_prediction

    from esu.cli.cmd_validate import timed_progress

    progress = timed_progress()
    model = load_model(args.model)
    config = load_controller(args.controller)
    spec = load_spec(args.spec) if args.spec else Spec()
    if args.max_e_tau_um is not None:
        spec = dataclasses.replace(spec, max_abs_e_tau_m=args.max_e_tau_um * 1e-6)
    progress(f"reading {args.log}")
    log = read_log(args.log)
    given = load_sensor(args.sensor) if args.sensor else None
    dist = disturbance_from_log(log, model, source=str(args.log), sensor=given, progress=progress)
    sensor = dist.sensor
    if args.sensor_delay_samples is not None:
        sensor = dataclasses.replace(sensor, delay_samples=args.sensor_delay_samples)
    progress("replaying through plant, stabilizer and sensor model")
    pred = predict(dist, model, config, sensor=sensor, spec=spec, rng=np.random.default_rng(args.seed))
    val = None
    if args.measured:
        progress(f"reading {args.measured}")
        val = validate_prediction(pred, read_log(args.measured), name=str(args.measured))
    result = RunResult(str(args.log), pred, val)
    if args.report:
        path = write_report(args.report, [result], model, config, model_label=str(args.model), progress=progress)
        (path.parent / "sensor_model.json").write_text(sensor.to_json(), encoding="utf-8")
        progress(f"report: {path} (and sensor_model.json)")
    if args.json:
        print_json(result.summary())
    else:
        s = result.summary()
        print(f"verdict: {s['verdict']}")
        for c in pred.verdict.checks:
            print(f"  {c.describe()}")
        print(verdict_text([result]))
    return 0
