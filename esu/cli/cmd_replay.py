"""``esu replay``: predict the tool's tracking error by replaying a logged run.

Exit code 0: pass; 1: fail (a limit is exceeded with more than ``--max-risk`` probability over the
draws); 2: bad input.
"""

from __future__ import annotations

import argparse

from esu.cli._common import print_json
from esu.cli._options import DELAY_SAMPLES, output_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from esu.cli.cmd_validate import add_verdict_arguments

    parser.add_argument("log", help="reference run (springs blocked) or stabilized run to replay (MCAP)")
    parser.add_argument("--model", required=True, help="plant model JSON (esu identify -o model.json)")
    parser.add_argument("--controller", required=True, help="controller JSON (esu tune -o controller.json)")
    parser.add_argument("--measured", help="a measured stabilized run of the same trajectory to compare with")
    parser.add_argument("--report", metavar="DIR", type=output_dir("--report"), help="write report.html and the PNGs into DIR")
    parser.add_argument("--sensor", help="sensor model JSON (replay.SensorModel, e.g. the sensor_model.json of an "
                        "earlier --report on a reference run); default: estimated from LOG")
    parser.add_argument("--sensor-delay-samples", type=DELAY_SAMPLES, help="sensor delay in samples (default: 0)")
    parser.add_argument("--noise-from", nargs="+", default=[], metavar="LOG",
                        help="more logs of the same rig for the sensor-noise fit (open-loop identification runs: their "
                        "off-harmonic bins; what esu validate uses)")
    add_verdict_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from logging_io import read_log
    from replay.disturbance import disturbance_from_log
    from replay.files import load_controller, load_model, load_sensor
    from replay.montecarlo import DEFAULT_DRAWS, Draws
    from replay.predict import predict
    from replay.record import input_record
    from replay.report import RunResult, verdict_text, write_report
    from replay.validation import validate_prediction

    from esu.cli.cmd_validate import report_verdict, spec_from_args, timed_progress

    progress = timed_progress()
    model = load_model(args.model)
    config = load_controller(args.controller)
    spec = spec_from_args(args)
    draws = Draws.parse(args.draws) if args.draws else DEFAULT_DRAWS
    given = load_sensor(args.sensor) if args.sensor else None
    progress(f"reading {args.log}")
    log = read_log(args.log)
    noise_logs = [(str(p), read_log(p)) for p in args.noise_from]
    measured = None
    if args.measured:  # read every input before the replay, so a bad one fails at once
        progress(f"reading {args.measured}")
        measured = read_log(args.measured)
    dist = disturbance_from_log(log, model, source=str(args.log), sensor=given, progress=progress,
                                noise_logs=noise_logs)
    sensor = dist.sensor
    if args.sensor_delay_samples is not None:
        sensor = dataclasses.replace(sensor, delay_samples=args.sensor_delay_samples)
    progress(f"replaying through plant, stabilizer and sensor model ({draws.total} draws)")
    pred = predict(dist, model, config, sensor=sensor, spec=spec, seed=args.seed, max_risk=args.max_risk, draws=draws)
    val = None if measured is None else validate_prediction(pred, measured, name=str(args.measured))
    result = RunResult(str(args.log), pred, val)
    roles = {"log": args.log, "model": args.model, "controller": args.controller, "measured": args.measured,
             "sensor": args.sensor, "spec": args.spec}
    record = input_record(list(roles.items()) + [("noise", p) for p in args.noise_from])
    if args.report:
        from esu.cli._common import writing

        with writing(args.report, "report"):
            path = write_report(args.report, [result], model, config, model_label=str(args.model), progress=progress)
            (path.parent / "sensor_model.json").write_text(sensor.to_json(), encoding="utf-8")
        progress(f"report: {path} (and sensor_model.json)")
    if args.json:
        print_json({**result.summary(), **record})
    else:
        s = result.summary()
        print(f"verdict: {s['verdict']}")
        for c in pred.verdict.checks:
            print(f"  {c.describe()}")
        print(verdict_text([result]))
    return report_verdict("replay", [result])
