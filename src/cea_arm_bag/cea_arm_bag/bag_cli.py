"""``bag``: inspect recorded runs. Commands: info, plot, export, check, compare, resimulate, recover, animate.

Every failure is one line on stderr (``bag <command>: error: ...``) and a non-zero exit:
2 unreadable input or bad arguments, 1 a ``check`` that did not pass, a ``compare`` whose
runs differ beyond its tolerances or a ``resimulate`` whose states are not the recorded ones.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import BagError, BagReader

EXIT_FAILED_CHECK = 1
EXIT_ERROR = 2


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def _stamp(ns: int) -> str:
    s = ns / 1e9
    return time.strftime("%b %d %Y %H:%M:%S", time.gmtime(int(s))) + f".{int(ns % 1_000_000_000) // 1_000_000:03d} ({s:.9f})"


def cmd_info(args) -> int:
    with BagReader(args.bag) as bag:
        meta = bag.rosbag2_metadata
        lines = [
            f"Files:             {bag.path}",
            f"Bag size:          {_size(bag.size)}",
            "Storage id:        mcap",
            f"Profile:           {bag.header.profile} (library: {bag.header.library})",
            f"ROS Distro:        {meta.get('ros_distro', 'unknown')}",
            f"Duration:          {bag.duration_ns / 1e9:.9f}s",
            f"Start:             {_stamp(bag.start_ns)}",
            f"End:               {_stamp(bag.end_ns)}",
            f"Messages:          {bag.message_count}",
        ]
        duration = bag.duration_ns / 1e9
        first = True
        for topic in sorted(bag.topics):
            t = bag.topics[topic]
            rate = (t.message_count - 1) / duration if duration > 0 and t.message_count > 1 else 0.0
            label = "Topic information: " if first else " " * 19
            first = False
            lines.append(f"{label}Topic: {topic} | Type: {t.type_name} | Count: {t.message_count} | "
                         f"Serialization Format: {t.message_encoding} | Mean rate: {rate:.1f} Hz")
        if first:
            lines.append("Topic information: (none)")
        for k, (key, value) in enumerate(sorted(bag.custom_data.items())):
            lines.append(f"{'Custom data:       ' if k == 0 else ' ' * 19}{key}: {value}")
        print("\n".join(lines))
    return 0


def _load_run(bag: BagReader, namespace: str):
    from cea_arm_model import load_params

    from .run_data import load_run

    params = load_params()
    return params, load_run(bag, params.joint_names, namespace)


def _output_folder(path: Path) -> Path:
    """``path`` as the output folder of ``plot`` / ``export``, BagError if a file holds its place."""
    if path.exists() and not path.is_dir():
        raise BagError(f"-o {path}: exists and is not a folder")
    return path


def cmd_plot(args) -> int:
    from .run_plot import plot_run

    out = _output_folder(Path(args.output) if args.output
                         else Path(args.bag).with_suffix("").with_name(Path(args.bag).stem + "_plots"))
    with BagReader(args.bag) as bag:
        params, run = _load_run(bag, args.namespace)
        if "joint_states" not in run and "tracking_error" not in run:
            raise BagError(f"{args.bag}: no joint_states or tracking_error topic under namespace '{args.namespace}'")
        for path in plot_run(run, params, out):
            print(f"wrote {path}")
    return 0


def cmd_export(args) -> int:
    from .export_csv import export_topics

    out = _output_folder(Path(args.output) if args.output else Path(args.bag).with_name(Path(args.bag).stem + "_csv"))
    with BagReader(args.bag) as bag:
        topics = args.topics or None
        missing = [t for t in (topics or []) if t not in bag.topics]
        if missing:
            raise BagError(f"{args.bag}: no topic {', '.join(missing)} (has: {', '.join(sorted(bag.topics))})")
        for topic, (path, rows) in export_topics(bag, out, topics).items():
            print(f"{topic}: {rows} rows -> {path}")
    return 0


def cmd_check(args) -> int:
    from cea_arm_model import CONTROL_PERIOD, TRACKING_TOLERANCE

    from .run_check import bag_checks

    if args.max_tracking_error is None:
        args.max_tracking_error = TRACKING_TOLERANCE
    if args.period is None:
        args.period = CONTROL_PERIOD
    if not args.max_tracking_error > 0:
        raise BagError(f"--max-tracking-error must be > 0, got {args.max_tracking_error}")
    if not args.period > 0:
        raise BagError(f"--period must be > 0, got {args.period}")
    with BagReader(args.bag) as bag:
        params, run = _load_run(bag, args.namespace)
    verdicts = bag_checks(run, params.joint_names, params.torque_limit, args.max_tracking_error, args.period,
                          args.streams)
    for v in verdicts:
        print(v.line())
    passed = all(v.passed for v in verdicts)
    print(f"{'PASS' if passed else 'FAIL'}: {sum(v.passed for v in verdicts)}/{len(verdicts)} checks hold")
    return 0 if passed else EXIT_FAILED_CHECK


def cmd_compare(args) -> int:
    from cea_arm_model import CONTROL_PERIOD, load_params

    from .compare import compare_bags, report_lines
    from .compare_plot import plot_comparison

    tolerances = {"position": args.position_tol, "error": args.error_tol, "torque": args.torque_tol}
    bad = [f"--{k}-tol" for k, v in tolerances.items() if not v >= 0]
    if bad:
        raise BagError(f"{', '.join(bad)} must be >= 0")
    params = load_params()
    started = time.monotonic()
    comparison = compare_bags(args.a, args.b, params.joint_names, params.torque_limit, tolerances, args.namespace,
                              align=args.align, period=CONTROL_PERIOD)
    print(f"A: {args.a}\nB: {args.b}")
    for line in report_lines(comparison, params.joint_names):
        print(line)
    if not args.no_plots:
        out = _output_folder(Path(args.output) if args.output
                             else Path(args.a).with_name(f"{Path(args.a).stem}_vs_{Path(args.b).stem}"))
        for path in plot_comparison(comparison, params.joint_names, out):
            print(f"wrote {path}")
    print(f"compared in {time.monotonic() - started:.2f} s")
    return 0 if comparison.agrees else EXIT_FAILED_CHECK


def cmd_resimulate(args) -> int:
    from .resimulate import resimulate

    if args.closed_loop:
        return forward_rerun([args.bag, "--expect-identical", "--namespace", args.namespace])

    result = resimulate(args.bag, args.namespace)
    r = result.record
    print(f"{args.bag}: simulated in {r['mode']} with physics_step {r['physics_step']:g} s, publish_rate "
          f"{r['publish_rate']:g} Hz, payload {r['payload_mass']:g} kg at {r['payload_position']} m, model sha256 "
          f"{r['model_sha256'][:12]}... (this install's)")
    print(f"re-simulated {result.periods} periods ({result.braked} braked) from the recorded applied torques: "
          f"{result.simulated:.3f} s simulated in {result.wall:.3f} s ({result.simulated / result.wall:.1f}x real time)")
    if result.identical:
        print("joint_states: IDENTICAL, bit for bit, positions and velocities at every stamp")
        return 0
    print(f"joint_states: DIFFER from {result.first_divergence:.3f} s; largest |recorded - re-simulated| position "
          f"{np.round(result.largest_position, 9).tolist()} rad, velocity {np.round(result.largest_velocity, 9).tolist()} rad/s")
    return EXIT_FAILED_CHECK


def cmd_recover(args) -> int:
    from .recover import recover_bag

    src = Path(args.bag)
    out = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    report = recover_bag(src, out)
    print(f"recovered {report.messages_kept} messages from {report.chunks_kept} complete chunks into {out} "
          f"({report.chunks_dropped} damaged chunks dropped, scan stopped at byte {report.stopped_at_byte} "
          f"of {report.file_size}{', file ended cleanly' if report.clean_end else ', file was truncated'})")
    return 0


def cmd_animate(args) -> int:
    from cea_arm_model import load_params

    from .animate import animate_bag

    out = Path(args.output) if args.output else Path(args.bag).with_name(Path(args.bag).stem + "_animation.gif")
    view = {"view_angles": tuple(args.view)} if args.view else {}
    started = time.monotonic()
    written = animate_bag(args.bag, load_params(), out, namespace=args.namespace, fps=args.fps, speed=args.speed,
                          start=args.start, end=args.end, trail=args.trail, mp4=args.mp4, **view)
    for path in written:
        print(f"wrote {path}")
    print(f"animation written in {time.monotonic() - started:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .run_check import CHECKED_STREAMS

    parser = argparse.ArgumentParser(prog="bag", description="Inspect cea_arm MCAP bags (rosbag2 format).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                help="info, plot, export, check, compare, resimulate, rerun, recover or animate")
    p = sub.add_parser("info", help="file, size, duration, start/end, per-topic type, count, rate")
    p.add_argument("bag")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("plot", help="PNG figures: positions, velocities, torques, tracking error")
    p.add_argument("bag")
    p.add_argument("-o", "--output", help="folder for the PNGs (default <bag>_plots)")
    p.add_argument("--namespace", default="/", help="the arm's namespace in the bag (default /)")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("export", help="one CSV per topic")
    p.add_argument("bag")
    p.add_argument("-o", "--output", help="folder for the CSVs (default <bag>_csv)")
    p.add_argument("--topics", nargs="*", help="only these topics")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("check", help="verdicts: tracking error, torque limits, gaps; exit 0 only if all hold")
    p.add_argument("bag")
    p.add_argument("--max-tracking-error", type=float, help="per joint [rad] (default: the report's Q20 "
                   "criterion, cea_arm_model.TRACKING_TOLERANCE)")
    p.add_argument("--period", type=float, help="nominal period of the streams [s] (default: the control "
                   "period, cea_arm_model.CONTROL_PERIOD)")
    p.add_argument("--streams", nargs="*", default=list(CHECKED_STREAMS),
                   help="1 kHz streams checked for gaps")
    p.add_argument("--namespace", default="/", help="the arm's namespace in the bag (default /)")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("compare", help="two runs on simulated time: per joint differences, saturations, motions, "
                       "outcomes, overlay plots; exit 0 only if they agree within the tolerances")
    p.add_argument("a", help="bag A")
    p.add_argument("b", help="bag B")
    p.add_argument("--position-tol", type=float, default=0.0, help="joint positions [rad] (default 0: identical)")
    p.add_argument("--error-tol", type=float, default=0.0, help="tracking error [rad] (default 0)")
    p.add_argument("--torque-tol", type=float, default=0.0, help="applied torques and commands [N m] (default 0)")
    p.add_argument("-o", "--output", help="folder for the overlay plots (default <A>_vs_<B> beside A)")
    p.add_argument("--no-plots", action="store_true", help="only the report and the exit status")
    p.add_argument("--align", choices=("stamps", "motions"), default="stamps",
                   help="stamps: the simulated times both runs have (default; a re-run of the same goals); "
                        "motions: B shifted motion by motion onto A's motion starts (goals sent at other times)")
    p.add_argument("--namespace", default="/", help="the arm's namespace in both bags (default /)")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("resimulate", help="the recorded applied torques through the simulator core again, with the "
                       "run's recorded parameters: exit 0 only if every state comes out bit for bit the same")
    p.add_argument("bag")
    p.add_argument("--closed-loop", action="store_true",
                   help="the run's goals through a new planner, controller and simulator instead (`bag rerun` with "
                        "no change; its bag is written beside BAG): exit 0 only if the run comes out the same")
    p.add_argument("--namespace", default="/", help="the arm's namespace in the bag (default /)")
    p.set_defaults(func=cmd_resimulate)
    sub.add_parser("rerun", add_help=False,
                   help="the run's goals again on a new lockstep stack with parameters changed (-p NAME:=VALUE), "
                        "a new bag: cea_arm_bringup's rerun (`bag rerun --help`)")
    p = sub.add_parser("recover", help="salvage a truncated/damaged bag into a new valid one")
    p.add_argument("bag")
    p.add_argument("-o", "--output", help="new bag (default <bag>.recovered.mcap; never overwritten)")
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser("animate", help="GIF of the run (3D arm, tool trail, goal, time, motion); MP4 too with ffmpeg")
    p.add_argument("bag")
    p.add_argument("-o", "--output", help="the GIF to write (default <bag>_animation.gif)")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second of the animation (default 15, <= 50)")
    p.add_argument("--speed", type=float, default=1.0, help="run seconds per animation second (default 1)")
    p.add_argument("--start", type=float, default=0.0, help="window start [s] after the first joint_states (default 0)")
    p.add_argument("--end", type=float, default=None, help="window end [s] after the first joint_states (default: the last)")
    p.add_argument("--trail", type=float, default=2.0, help="tool trail length [s] (default 2)")
    p.add_argument("--view", type=float, nargs=2, metavar=("ELEV", "AZIM"), default=None,
                   help="camera elevation and azimuth [deg] (default 25 -130)")
    p.add_argument("--mp4", action="store_true", help="also write <output>.mp4 (needs ffmpeg; skipped with a note without)")
    p.add_argument("--namespace", default="/", help="the arm's namespace in the bag (default /)")
    p.set_defaults(func=cmd_animate)
    return parser


def forward_rerun(argv) -> int:
    """``bag rerun ...``: becomes cea_arm_bringup's ``rerun`` with the same arguments (it starts
    the stack, which this package does not import). EXIT_ERROR when that is not installed."""
    import os

    from cea_arm_ros.processes import ExecutableNotFound, resolve_executable

    try:
        exe = resolve_executable("cea_arm_bringup", "rerun")
    except ExecutableNotFound as err:
        print(f"bag rerun: error: needs cea_arm_bringup's rerun (it starts the stack): {err}", file=sys.stderr)
        return EXIT_ERROR
    sys.stdout.flush()
    os.execv(str(exe), [str(exe), *argv])


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["rerun"]:
        return forward_rerun(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    where = getattr(args, "bag", None) or f"{args.a} / {args.b}"   # compare has two bags
    try:
        return args.func(args)
    except BagError as err:
        print(f"bag {args.command}: error: {err}", file=sys.stderr)
    except OSError as err:  # named by the file it is about: the bag or an output
        print(f"bag {args.command}: error: {err.filename or where}: {err.strerror or err}", file=sys.stderr)
    except Exception as err:  # noqa: BLE001 - never a traceback for the user
        print(f"bag {args.command}: error: {where}: {type(err).__name__}: {err}", file=sys.stderr)
    return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
