"""Command line: `tdcr-lite <command>` (or `python -m tdcr_lite <command>`).

  reproduce   the main job: check the shipped dataset, measure and draw the calibration figures
  make-data   collect a dataset on the synthetic robot and save it
  calibrate   measure the robot's calibration figures into figures/
  info        describe a dataset file
"""
from __future__ import annotations

import argparse
import shlex
import sys

from .runtime import configure_threads


def _make_data(args) -> int:
    from .collect import CollectionConfig
    from .reproduce import make_dataset

    cfg = CollectionConfig(n_sessions=args.sessions, duration_s=args.duration, seed=args.seed)
    ds = make_dataset(cfg, args.out, command="tdcr-lite " + " ".join(shlex.quote(a) for a in args.argv))
    print(f"wrote {args.out}: {len(ds.session_ids)} sessions, {ds.obs.shape[0]} steps at {1 / ds.dt_s:.0f} Hz")
    return 0


def _calibrate(args) -> int:
    from .reproduce import calibration_figures

    report = calibration_figures(args.out)
    for k, v in report["numbers"].items():
        print(f"{k:28s} {v:10.3f}")
    return 0 if all(report["within_targets"].values()) else 1


def _reproduce(args) -> int:
    from .reproduce import reproduce

    result = reproduce(args.data, args.out)
    ok = result["dataset"]["matches"] and all(result["calibration"]["within_targets"].values())
    return 0 if ok else 1


def _info(args) -> int:
    from . import data

    ds = data.load(args.path)
    split = data.split_sessions(ds.session_ids)
    print(f"{args.path}: format {ds.meta['format']} v{ds.meta['format_version']}, {ds.obs.shape[0]} steps, "
          f"{len(ds.session_ids)} sessions at {ds.meta['rate_hz']:.0f} Hz, seed {ds.meta['seed']}")
    print(f"made by: {ds.meta.get('command') or '(unknown)'}")
    print(f"default split: {split}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tdcr-lite", description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default 1, or $TDCR_THREADS)")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reproduce", help="the main job (dataset check, calibration figures)")
    p.add_argument("--data", default="data_sample/tdcr_sample.npz", help="dataset file (.npz)")
    p.add_argument("--out", default="figures", help="output folder")
    p.set_defaults(run=_reproduce)

    p = sub.add_parser("make-data", help="collect a dataset on the synthetic robot")
    p.add_argument("--out", default="data_sample/tdcr_sample.npz", help="output file (.npz)")
    p.add_argument("--sessions", type=int, default=12, help="number of sessions")
    p.add_argument("--duration", type=float, default=60.0, help="seconds per session")
    p.add_argument("--seed", type=int, default=0, help="seed of commands, session physics and noise")
    p.set_defaults(run=_make_data)

    p = sub.add_parser("calibrate", help="measure the robot's calibration figures")
    p.add_argument("--out", default="figures", help="output folder")
    p.set_defaults(run=_calibrate)

    p = sub.add_parser("info", help="describe a dataset file")
    p.add_argument("path")
    p.set_defaults(run=_info)

    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.argv = argv  # recorded in the files a command writes
    configure_threads(args.threads)
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError) as exc:  # bad input: a clear message, not a traceback
        print(f"tdcr-lite {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
