"""tdcr-lite: the synthetic tendon-driven continuum robot, its dynamics surrogate, reference-augmented tracking
policies and the Jacobian baseline; the paper's reproduction. Also `python -m tdcr_lite <command>`.

commands (typical time on a 2-core laptop CPU, 1 thread):
  reproduce         the main job: every figure and number into figures/ (about 6 min, two processes; --retrain: about 1 h more, estimated)
  make-data         collect a dataset on the synthetic robot and save it (20 s for the shipped 40 x 30 s)
  calibrate         measure the robot's calibration figures into figures/ (7 s)
  train-surrogate   train (or resume) the dynamics surrogate of eq. (1), or the memoryless MLP (8 min / 2.5 min)
  train-policy      train (or resume) the shipped or the ablation policies through the surrogate (600 iterations, 0.21-0.23 s each)
  tune-policy       the documented choices of alpha, N_p, beta and the augmentation (about 30 policies, 1-2 h)
  jacobian-sweep    the gain, damping and rotation-weight sweep of the Jacobian baseline on the tuning set at each speed (about 1 min)
  setpoint-hold     the Jacobian baseline at rising gains and the policies holding a setpoint step (7 s)
  track             run a controller on the robot along letters or user references, in one batch (2-5 s)
  oracle            the floor (MPPI through exact copies of the true robot, privileged) and the same planner through the surrogate (about 30 min)
  seeds             Table I's rows over training seeds, on the letters and the held-out family: means with intervals (about 2 h; --train: about 3 h more)
  seed-tuning       alpha per arm (beta for the position-only policy) as the mean over three training seeds, at N_p = 250 and at the shipped N_p = 100, on the tuning set (about 6 min; --train: about 3 h more on 2 cores, estimated from its stacks)
  heldout           Table I on a held-out family of 21 paths beside the letters (about 10 min; --place: about 5 min more)
  info              describe a dataset file (1 s)

Default paths are the repository's (data_sample/, figures/), wherever the command runs from.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import shlex
import sys

from . import config_options
from .runtime import MAX_THREADS, configure_threads, show_progress

# Bounds of the arguments, checked before any work starts. Speeds: the letters run at 23-58 mm/s, the data at
# 12-90; below 5 mm/s a letter's reference grows past 10 000 steps. Sessions x duration: up to 3 M steps (0.5 GB).
SPEED_RANGE_MM_S = (5.0, 150.0)
DURATION_RANGE_S = (1.0, 300.0)
MAX_SESSIONS = 200
MAX_GAIN_PER_S = 100.0  # eq. (4)'s K: the sweep's largest is 20 /s
MAX_DAMPING = 10.0  # eq. (4)'s relative damping: the sweep's largest is 0.5


POLICY_TRAIN_TITLE = ("the training configuration (PolicyTrainConfig; eq. (7)-(10) and section III): every field, "
                      "its default the augmented policy's (another --name starts from its own); any of them "
                      "needs --out")
POLICY_TRAIN_RENAMES = {"horizon_steps": "horizon"}  # N_p's option keeps its short name
SURROGATE_TRAIN_TITLE = ("the training configuration (SurrogateTrainConfig; eq. (1)): every field, its default "
                         "the shipped one's")

SCHEDULER_TIMEOUT_S = 5.0  # how long --scheduler waits for a Dask scheduler to answer (with the imports, under 10 s)
SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")  # distributed's address protocols


class SchedulerUnreachable(ValueError):
    """--scheduler names an address where no Dask scheduler answers."""


def _scheduler(text: str) -> str:
    """argparse type: a Dask scheduler address, PROTOCOL://HOST:PORT with a port from 1 to 65535."""
    scheme, sep, rest = text.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or scheme not in SCHEDULER_SCHEMES or not colon or not host or not port.isdigit() \
            or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a scheduler address such as tcp://host:8786 (a port from 1 to "
                                         f"65535), got {text!r}")
    return text


def _bounded(low: float, high: float, unit: str, low_open: bool = False):
    """argparse type: a finite number in [low, high] (low excluded with low_open), in `unit`."""
    def parse(text: str) -> float:
        expected = f"a number {'>' if low_open else '>='} {low:g} and <= {high:g} {unit}".rstrip()
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not (math.isfinite(value) and (value > low if low_open else value >= low) and value <= high):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value
    return parse


def _int_range(low: int, high: int):
    """argparse type: an integer in [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}")
        return value
    return parse


def _output_file(text: str) -> str:
    """argparse type: a file to write, relative to the current folder; not a folder, not under a file."""
    from pathlib import Path

    path = Path(text).absolute()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder; expected a file to write")
    parent = next((p for p in path.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {parent} is a file, not a folder")
    _writable(text, parent)
    return str(path)


def _writable(text: str, folder) -> None:
    """argparse check: this process may make files in folder (the nearest existing folder of an output)."""
    import os

    if folder is not None and not os.access(folder, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: {folder} is not writable by this user; expected a folder you may "
                                         "write to")


def _output_folder(text: str) -> str:
    """argparse type: a folder to write into (made if missing), relative to the current folder; not a file."""
    from pathlib import Path

    path = Path(text).absolute()
    existing = next((p for p in (path, *path.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {existing} is a file; expected a folder")
    _writable(text, existing)
    return str(path)


def _device(text: str) -> str:
    """argparse type: 'cpu', or 'cuda' / 'cuda:N' where torch sees that GPU."""
    import torch

    if text == "cpu":
        return text
    if text == "cuda" or (text.startswith("cuda:") and text[5:].isdigit()):
        index = int(text[5:]) if ":" in text else 0
        if not torch.cuda.is_available() or index >= torch.cuda.device_count():
            raise argparse.ArgumentTypeError(f"{text!r}: torch sees {torch.cuda.device_count()} CUDA device(s) here")
        return text
    raise argparse.ArgumentTypeError(f"expected cpu, cuda or cuda:N, got {text!r}")


PAPER_SURROGATE = "build/surrogate_paper.pt"  # train-surrogate --paper's default: GPU work, never the tiny one


def _not_default_data(args) -> bool:
    """Whether --data names a dataset other than the shipped one."""
    from pathlib import Path

    from .paper import artefacts

    return Path(args.data).absolute().resolve() != artefacts.path(artefacts.DATASET).resolve()


def _check_output(args, kind: str, target=None, regenerates=None, changes=()) -> None:
    """The one rule for a file a command writes (`outputs.check_output`), for target (default: --out) of a `kind`
    file; regenerates: the command's own shipped output (relative to the repository), or None."""
    from .outputs import check_output
    from .paper import artefacts

    check_output(target or args.out, kind, artefacts.REPO, changes=changes,
                 regenerates=artefacts.path(regenerates) if regenerates else None,
                 replace=getattr(args, "replace_shipped", None))


def _make_data(args) -> int:
    from dataclasses import replace

    from .paper import artefacts
    from .paper.config import COLLECTION
    from .paper.dataset_check import make_dataset

    cfg = replace(COLLECTION, n_sessions=args.sessions, duration_s=args.duration, seed=args.seed)
    changes = [flag for flag, field in (("--sessions", "n_sessions"), ("--duration", "duration_s"), ("--seed", "seed"))
               if getattr(cfg, field) != getattr(COLLECTION, field)]
    _check_output(args, "dataset", regenerates=artefacts.DATASET, changes=changes)
    # the shipped configuration is recorded as the command that makes it, however its defaults were spelled
    command = "tdcr-lite " + " ".join(shlex.quote(a) for a in args.argv) if changes else "tdcr-lite make-data"
    ds = make_dataset(cfg, args.out, command=command)
    print(f"wrote {args.out}: {len(ds.session_ids)} sessions, {ds.obs.shape[0]} steps at {1 / ds.dt_s:.0f} Hz")
    return 0


def _calibrate(args) -> int:
    from .paper import calibration_stage

    report = calibration_stage.stage(args.out)
    for k, v in report["numbers"].items():
        print(f"{k:28s} {v:10.3f}")
    return 0 if all(report["within_targets"].values()) else 1


def _docs(args) -> int:
    from .paper import doc_tables

    if args.check:
        stale = doc_tables.stale()
        for doc in stale:
            print(f"{doc}: a table differs from the stored files (tdcr-lite docs redraws it)")
        return 1 if stale else 0
    for doc in doc_tables.update():
        print(f"redrew {doc}")
    return 0


def _reproduce(args) -> int:
    """The main job (`reproduce.reproduce`), after the retrain's task graph with --retrain (`retrain.run`, whose
    last task is the main job); then the docs' tables redrawn from the repository's figures/ (`doc_tables`)."""
    from pathlib import Path

    from .paper import artefacts, doc_tables
    from .paper.reproduce import reproduce

    in_repo = Path(args.out).resolve() == artefacts.path(artefacts.FIGURES).resolve()
    if in_repo:
        doc_tables.stale()  # the studies' stored files are drawn at the end too: a damaged one is named now
    if not args.retrain:
        if args.scheduler or args.workers is not None:
            raise ValueError("--scheduler and --workers run the retrain's task graph: they need --retrain")
        result = reproduce(args.data, args.out, processes=args.processes)
    else:
        import torch

        from .paper import retrain

        with _graph_client(args, "--retrain") as client:
            graph = retrain.retrain_graph(args.data, args.out, processes=args.processes)
            result = retrain.run(graph, client, threads=torch.get_num_threads())["evaluation"]
    if in_repo:  # the docs' tables are drawings of figures/: redrawn when a number moved, untouched otherwise
        for doc in doc_tables.update():
            print(f"redrew the tables of {doc}")
    ok = result["dataset"]["matches"] and all(result["calibration"]["within_targets"].values())
    return 0 if ok else 1


def _refuses(address: str) -> None:
    """ConnectionRefusedError at once where nothing listens at a tcp:// address; distributed would retry until its
    timeout. Any other address, or any other answer, is left to distributed."""
    import socket

    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=SCHEDULER_TIMEOUT_S).close()
    except ConnectionRefusedError:
        raise
    except OSError:
        return


@contextlib.contextmanager
def _graph_client(args, flag: str):
    """Where a task graph runs: None (here, one task after another) for --workers 0, else a Dask client on a
    running scheduler (--scheduler) or on a local cluster of --workers processes."""
    if args.scheduler and args.workers is not None:
        raise ValueError(f"--workers {args.workers} and --scheduler {args.scheduler}: the scheduler's workers run "
                         "the graph (--workers sizes a local cluster); give one of them")
    if args.workers == 0:
        yield None
        return
    from .paper import retrain

    try:
        from distributed import Client
    except ImportError:
        raise ValueError(f"{flag} runs its task graph on Dask distributed, which is not installed: pip install "
                         "-e .[cluster] (or --workers 0 runs it here, one task after another)") from None
    if args.scheduler:
        try:
            _refuses(args.scheduler)
            client = Client(args.scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:  # distributed raises OSError("Timed out trying to connect ...")
            raise SchedulerUnreachable(f"--scheduler {args.scheduler}: no Dask scheduler answered within "
                                       f"{SCHEDULER_TIMEOUT_S:g} s ({type(exc).__name__}); start one with `dask "
                                       "scheduler`, or leave --scheduler out for a local cluster") from None
    with (client if args.scheduler else retrain.local_client(args.workers)) as client:
        yield client


def _train_surrogate(args) -> int:
    from . import data
    from .paper import artefacts, config
    from .surrogate import SurrogateConfig
    from .train_surrogate import train

    if args.paper and args.kind != "gru":
        raise ValueError("--paper trains the paper's 3 x 1024 GRU: it does not go with --kind mlp")
    cfg = config_options.applied(config.SURROGATE_TRAIN, config_options.changes(args))
    model_cfg = SurrogateConfig.paper() if args.paper else {"gru": config.GRU, "mlp": config.MLP_BASELINE}[args.kind]
    own = None if args.paper else {"gru": artefacts.SURROGATE, "mlp": artefacts.MLP}[args.kind]
    if args.out is None:  # the default follows what is trained: --kind, --paper
        args.out = str(artefacts.path(own if own else PAPER_SURROGATE))
    changes = config_options.flags(args) + (["--data"] if _not_default_data(args) else [])
    _check_output(args, "surrogate", regenerates=own, changes=changes)
    dataset = data.load(args.data, min_sessions=data.MIN_TRAINING_SESSIONS)
    _, history = train(dataset, model_cfg, cfg, args.out, resume=not args.no_resume, device=args.device)
    best = history.get("best_iteration")
    print(f"wrote {args.out}: {len(history['train_loss'])} iterations in {history['seconds']:.0f} s "
          f"({history['seconds'] / max(1, len(history['train_loss'])):.3f} s/it), best validation at iteration {best}")
    return 0


def _train_policy(args) -> int:
    from pathlib import Path

    from .paper import artefacts
    from .paper.config import ABLATION, SHIPPED
    from .paper.training import SEED_FIELD, entry, train_shipped

    names = {"all": list(SHIPPED), "ablation": list(ABLATION)}.get(args.name, [args.name])
    if args.out and len(names) != 1:
        raise ValueError("--out needs one --name")
    if args.seeds is not None and (len(names) != 1 or not args.out or "{seed}" not in Path(args.out).name):
        raise ValueError("--seeds needs one --name and an --out file name with {seed} in it, for example "
                         "--out build/seeds/augmented_seed{seed}.pt")
    overrides = config_options.flags(args, POLICY_TRAIN_RENAMES)
    if args.seeds is not None and "seed" in config_options.changes(args):
        raise ValueError("--seed and --seeds: give one (--seeds trains one policy per training seed)")
    if overrides and not args.out and not args.replace_shipped:  # a shipped checkpoint holds the shipped configuration
        raise ValueError(f"{', '.join(overrides)} change the shipped configuration: name the checkpoint to write "
                         "with --out, or pass --replace-shipped (the shipped checkpoints are written only with the "
                         "shipped configuration)")
    changes = overrides + (["--data"] if _not_default_data(args) else [])
    for name in names:
        own = entry(name)[0]
        targets = ([args.out.replace(SEED_FIELD, str(seed)) for seed in args.seeds] if args.seeds is not None
                   else [args.out or str(artefacts.path(own))])
        for target in targets:
            _check_output(args, "policy", target=target, regenerates=None if args.seeds is not None else own,
                          changes=changes)
    out = Path(args.out) if args.out else None  # absolute (`_output_file`): relative to the current folder
    records = train_shipped(args.data, names, changes=config_options.changes(args), out=out,
                            resume=not args.no_resume, seeds=args.seeds)
    for name, r in records.items():
        print(f"wrote {r['path']}: {r['iterations']} iterations in {r['seconds']:.0f} s, best validation at "
              f"iteration {r['best_iteration']}")
    return 0


def _jacobian_sweep(args) -> int:
    from pathlib import Path

    from .atomic import write_json
    from .paper.jacobian_sweep import sweep_jacobian

    result = sweep_jacobian()
    print(f"tuning set {', '.join(result['tuning']['paths'])} at {result['tuning']['speeds_mm_s']} mm/s")
    print("mode         K (1/s)  damping  w_R (mm/rad)  speed (mm/s)  position (mm)  orientation (deg)  pose cost  "
          "smoothness (mm/s per step)")
    for r in result["rows"]:
        print(f"{r['mode']:12s} {r['gain_per_s']:7.1f} {r['damping']:8.2f} {r['rotation_weight_mm_per_rad']:13g} "
              f"{str(r['speed_mm_s']):>13s} {r['position_mm']:14.1f} {r['orientation_deg']:18.2f} {r['pose_cost']:10.3f} "
              f"{r['smoothness_mm_s']:12.2f}")
    for mode, r in result["best"].items():
        print(f"one setting, chosen by {result['criterion']}: {mode} K = {r['gain_per_s']:g} /s, damping "
              f"{r['damping']:g}, w_R {r['rotation_weight_mm_per_rad']:g} mm/rad")
    for speed, r in result["best_per_speed"].items():
        print(f"at {speed} mm/s, chosen by {result['criterion']}: {r['mode']} K = {r['gain_per_s']:g} /s, damping "
              f"{r['damping']:g}, w_R {r['rotation_weight_mm_per_rad']:g} mm/rad")
    write_json(Path(args.out) / "jacobian_sweep.json", result)
    return 0


def _setpoint_hold(args) -> int:
    from pathlib import Path

    from .paper.setpoint import oscillation_stage
    from .paper.jacobian_sweep import read_sweep_best

    oscillation_stage(read_sweep_best(args.sweep), args.out)
    print(f"wrote {Path(args.out) / 'setpoint_hold.json'} and setpoint_hold.png")
    return 0


def _track(args) -> int:
    import numpy as np

    from . import reference_files, trajectories
    from .evaluation import track_many
    from .paper import artefacts

    if args.letter:
        refs = [trajectories.letter(name, args.speed) for name in args.letter]
    else:
        refs = reference_files.references_from_files(args.reference)
    if args.out and len(refs) != 1:
        raise ValueError(f"--out: saves one tip path; got {len(refs)} references")
    if args.out:
        _check_output(args, "tip path")
    other = ({"jacobian": ("--policy", "--surrogate"), "policy": ("--mode", "--gain", "--damping", "--sweep")}
             [args.controller])
    given = [flag for flag in other if getattr(args, flag[2:]) is not None]
    if given:
        raise ValueError(f"{', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply to --controller "
                         f"{args.controller}: leave {'it' if len(given) == 1 else 'them'} out")
    if args.controller == "jacobian":
        from .jacobian import JacobianController
        from .paper.jacobian_sweep import jacobian_for

        mode = args.mode or "hybrid"
        cfg = jacobian_for(mode, args.sweep or _repo(artefacts.JACOBIAN_SWEEP), gain_per_s=args.gain,
                           damping=args.damping)
        controller = JacobianController(cfg)
        print(f"Jacobian {mode}: K = {cfg.gain_per_s:g} /s, damping {cfg.damping:g}, "
              f"w_R {cfg.rotation_weight_mm_per_rad:g} mm/rad")
    else:
        controller = _policy_controller(args.policy or _repo(artefacts.CHECKPOINTS["augmented"]), args.surrogate)
    results = track_many(controller, refs)
    for result in results:
        print(f"{result.name}: {result.steps} steps, position error {result.position_mm:.2f} mm, orientation error "
              f"{result.orientation_deg:.2f} deg, smoothness {result.smoothness_mm_s:.2f} mm/s per step")
    if args.out:
        result = results[0]
        from .atomic import atomic_write

        with atomic_write(args.out, "wb") as f:
            np.save(f, result.tip_mm)
    return 0


def _policy_controller(policy_path: str, surrogate_path: str | None):
    """A policy deployed through its surrogate: the one given, else the one it was trained through (for the
    repository's shipped and ablation policies their configuration says which), else the shipped GRU. Refused when
    the two do not match (`deployment.check_surrogate`)."""
    from dataclasses import asdict
    from pathlib import Path

    from . import surrogate
    from .deployment import load_controller
    from .paper import artefacts
    from .paper.training import trained_surrogate_path

    known = trained_surrogate_path(policy_path)  # None: not one of the repository's named policies
    path = surrogate_path or str(artefacts.path(known or artefacts.SURROGATE))
    model = surrogate.load(path)[0]
    expected = None  # the surrogate the policy trained through, where the user names another file
    if known and Path(path).resolve() != artefacts.path(known).resolve():
        expected = asdict(surrogate.load(artefacts.path(known))[0].config)
    return load_controller(policy_path, model, surrogate_path=path, expected=expected)


def _info(args) -> int:
    from . import data

    ds = data.load(args.path)
    split = (data.split_sessions(ds.session_ids) if len(ds.session_ids) >= data.MIN_TRAINING_SESSIONS
             else f"none: {len(ds.session_ids)} session(s), a training needs {data.MIN_TRAINING_SESSIONS}")
    print(f"{args.path}: format {ds.meta['format']} v{ds.meta['format_version']}, {ds.obs.shape[0]} steps, "
          f"{len(ds.session_ids)} sessions at {ds.meta['rate_hz']:.0f} Hz, seed {ds.meta['seed']}")
    print(f"made by: {ds.meta.get('command') or '(unknown)'}")
    print(f"default split: {split}")
    return 0


def _repo(relative: str) -> str:
    """A default path: the repository's own file (shown in --help)."""
    from .paper.artefacts import REPO

    return str(REPO / relative)


REPRODUCE_DESCRIPTION = """The main job (about 6 min on 2 cores). Writes into --out, replacing what is there:
  calibration.{json,md} and the robot's PNGs (robot_3d, hysteresis_loop, step_response, path_dependence,
    session_drift); surrogate_horizon.{json,md,png}, surrogate_long_run.png: the surrogate against its baselines;
  jacobian_sweep.json, table1.{json,md}, fig2_tracking.png: Table I and Fig. 2;
  start.{json,png}: how long each controller takes to reach and hold the first pose, and an offset start;
  ablation.{json,md,png}: one ingredient of the method removed per policy;
  setpoint_hold.{json,png}: the baseline's self-excited oscillation;
  sweeps.json, fig3_surrogate_vs_robot.png, fig4_lookahead.png, fig5_horizon.png; fig1_robot.png,
    fig1_pipeline.png; results.json: every number with the seeds and configurations.
Into the repository's figures/, it then redraws the tables of README.md and docs/ from them (`tdcr-lite docs`).
Timings and the code version go to build/run_record.json (untracked), so on an unchanged checkout the rerun
leaves git status clean, on another CPU too: JSON floats are stored at 6 significant digits, a file whose numbers
the rerun repeats is kept, and tables and PNGs are drawn from the stored numbers (a PNG redrawn only when they
change; delete it to redraw it). --retrain first retrains the surrogates, every shipped policy, the ablation and the
sweep policies from the data, overwriting data_sample/: a task graph (the data, the surrogates, one task per
policy, the evaluation) on a local Dask cluster, or on a running scheduler (--scheduler). Resumable: a finished
model is not trained again, and a task whose worker died reruns from its last saved state. On a SLURM cluster:
  dask scheduler --port 8786 &                                # on the login node
  srun -n 8 dask worker tcp://HOST:8786 --nthreads 1          # the workers, in the same checkout
  tdcr-lite reproduce --retrain --scheduler tcp://HOST:8786"""

TRACK_EPILOG = """reference file (--reference): T rows, one per 20 ms control step, of x, y, z (mm) and the rotation vector
rx, ry, rz (rad) of the tip in the robot's base frame; .npy (T x 6) or .csv (comma-separated, a header line
allowed), real numbers only. Each reference is checked, the first offending step named: at most 5000 steps (100
s; a file of at most 10 MB), a rotation vector of at most pi rad, a tip move of at most 5 mm per step (the motors
at full speed move it by about 3 mm), and every point in the reachable workspace.
The robot is pre-positioned at the reference's first point, the controller reaches and holds it for 8 s, then
tracks. The home pose
(bend angles 0.45 / 0.30 / 0.35 rad in planes 0 / -60 / 60 deg) puts the tip at (269.0, -46.6, 517.1) mm with
rotation vector (-0.033, 0.771, 0.055) rad; the letters are drawn in the plane tangent to the workspace there.
Example: data_sample/reference_O_38mm_s.csv (the letter O at 38 mm/s), or any
`trajectories.letter(name, speed).poses` saved with numpy."""


class _Parser(argparse.ArgumentParser):
    """An argument error in one line, naming the command and the argument (no usage block: --help has it)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every option's default shown; descriptions and epilogs kept as written."""


def _replace_shipped_option(p) -> None:
    """--replace-shipped, for a command that regenerates a shipped file (`outputs.check_output`)."""
    p.add_argument("--replace-shipped", action="store_true",
                   help="allow replacing a shipped file of data_sample/ with a variant of its configuration")


def build_parser() -> argparse.ArgumentParser:
    """The command line: every command, every option with its help and default."""
    from .paper import artefacts, config

    fmt = _HelpFormatter
    intro = __doc__.split("\n\n")[0] + "\n\n" + __doc__.strip().split("\n\n")[-1]  # the list comes from the parsers
    parser = _Parser(prog="tdcr-lite", description=intro,
                                     epilog="times: a 2-core laptop CPU, 1 thread. `tdcr-lite <command> --help` for more.",
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=_int_range(1, MAX_THREADS), default=None,
                        help="torch threads (default 1, or $TDCR_THREADS)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="command")
    data_file = _repo(artefacts.DATASET)
    figures = _repo(artefacts.FIGURES)

    p = sub.add_parser("reproduce", formatter_class=fmt,
                       help="the main job: every figure and number into figures/ (about 6 min; --retrain about 1 h more, estimated)",
                       description=REPRODUCE_DESCRIPTION)
    p.add_argument("--data", default=data_file, help="dataset file (.npz)")
    p.add_argument("--out", type=_output_folder, default=figures, help="output folder")
    p.add_argument("--retrain", action="store_true",
                   help="retrain the shipped models from the data first, as a task graph on Dask distributed "
                        "(resumable; pip install -e .[cluster])")
    p.add_argument("--scheduler", type=_scheduler, default=None, metavar="ADDRESS",
                   help="with --retrain: a running Dask scheduler (tcp://host:8786) instead of a local cluster")
    p.add_argument("--workers", type=_int_range(0, MAX_THREADS), default=None,
                   help="with --retrain: local cluster workers, one torch thread each (default: one per core; 0: no "
                        "cluster, every task here one after another)")
    p.add_argument("--processes", type=int, choices=(1, 2), default=2,
                   help="2: the stages that need nothing from Table I run in a second process (the same files)")
    p.set_defaults(run=_reproduce)

    p = sub.add_parser("train-surrogate", formatter_class=fmt,
                       help="train (or resume) the surrogate of eq. (1) or the memoryless MLP (8 / 2.5 min)")
    p.add_argument("--kind", choices=("gru", "mlp"), default="gru", help="recurrent surrogate or memoryless MLP")
    p.add_argument("--paper", action="store_true", help="the paper's size (3 x 1024 GRU): GPU work")
    p.add_argument("--data", default=data_file, help="dataset file (.npz)")
    p.add_argument("--out", type=_output_file, default=None,
                   help=f"best checkpoint (.pt; default: {artefacts.SURROGATE} for gru, {artefacts.MLP} for mlp, "
                        f"{PAPER_SURROGATE} with --paper)")
    p.add_argument("--no-resume", action="store_true", help="start afresh even if a run state exists")
    p.add_argument("--device", type=_device, default="cpu", help="cpu or cuda (cuda:N)")
    _replace_shipped_option(p)
    config_options.add_options(p, config.SURROGATE_TRAIN, SURROGATE_TRAIN_TITLE)
    p.set_defaults(run=_train_surrogate)

    p = sub.add_parser("train-policy", formatter_class=fmt,
                       help="train (or resume) the shipped policies through the surrogate (600 iterations, 0.21-0.23 s each at N_p = 100)")
    p.add_argument("--name", choices=("all", "ablation", *config.SHIPPED, *config.ABLATION), default="all",
                   help="which policy: all shipped ones, all ablation ones, or one")
    p.add_argument("--data", default=data_file, help="dataset file (.npz)")
    config_options.add_options(p, config.SHIPPED["augmented"].train, POLICY_TRAIN_TITLE, renames=POLICY_TRAIN_RENAMES)
    p.add_argument("--out", type=_output_file, default=None,
                   help="write here instead of the shipped checkpoint (one --name)")
    p.add_argument("--seeds", type=_int_range(0, 2**32 - 1), nargs="+", default=None,
                   help="train one policy per training seed, one after another (one --name; --out names the "
                        "files, with {seed} in the name)")
    p.add_argument("--no-resume", action="store_true", help="start afresh even if a run state exists")
    _replace_shipped_option(p)
    p.set_defaults(run=_train_policy)

    p = sub.add_parser("make-data", formatter_class=fmt, help="collect a dataset on the synthetic robot (20 s for the shipped one)")
    p.add_argument("--out", type=_output_file, default=data_file, help="output file (.npz)")
    p.add_argument("--sessions", type=_int_range(1, MAX_SESSIONS), default=config.COLLECTION.n_sessions,
                   help=f"number of sessions (1-{MAX_SESSIONS})")
    p.add_argument("--duration", type=_bounded(*DURATION_RANGE_S, "s"), default=config.COLLECTION.duration_s,
                   help=f"seconds per session ({DURATION_RANGE_S[0]:g}-{DURATION_RANGE_S[1]:g})")
    p.add_argument("--seed", type=_int_range(0, 2**32 - 1), default=config.COLLECTION.seed,
                   help="seed of commands, session physics and noise")
    _replace_shipped_option(p)
    p.set_defaults(run=_make_data)

    p = sub.add_parser("calibrate", formatter_class=fmt, help="measure the robot's calibration figures (7 s)")
    p.add_argument("--out", type=_output_folder, default=figures, help="output folder")
    p.set_defaults(run=_calibrate)

    p = sub.add_parser("jacobian-sweep", formatter_class=fmt, help="sweep the Jacobian baseline's gain, damping and rotation weight on the tuning set at each speed (about 1 min)")
    p.add_argument("--out", type=_output_folder, default=figures, help="output folder for jacobian_sweep.json")
    p.set_defaults(run=_jacobian_sweep)

    sweep_file = _repo(artefacts.JACOBIAN_SWEEP)
    p = sub.add_parser("setpoint-hold", formatter_class=fmt,
                       help="the Jacobian baseline at rising gains and the policies holding a setpoint step: "
                            "self-excited oscillation (7 s)")
    p.add_argument("--out", type=_output_folder, default=figures, help="output folder for setpoint_hold.json and .png")
    p.add_argument("--sweep", default=sweep_file, help="the sweep the dampings come from")
    p.set_defaults(run=_setpoint_hold)

    p = sub.add_parser("track", formatter_class=fmt, epilog=TRACK_EPILOG,
                       help="track letters or user references on the robot, in one batch (2-5 s)")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--letter", nargs="+", choices=("R", "O", "B", "T", "line", "figure8"),
                       help="one or more test letters, or the tuning figure eight")
    which.add_argument("--reference", nargs="+", help="one or more reference files (.npy or .csv; format below)")
    p.add_argument("--speed", type=_bounded(*SPEED_RANGE_MM_S, "mm/s"), default=23.0,
                   help=f"tip speed for the letters, mm/s ({SPEED_RANGE_MM_S[0]:g}-{SPEED_RANGE_MM_S[1]:g})")
    p.add_argument("--controller", choices=("jacobian", "policy"), default="jacobian", help="which controller")
    p.add_argument("--mode", choices=("feedforward", "feedback", "hybrid"), default=None,
                   help="Jacobian variant (None: hybrid)")
    p.add_argument("--gain", type=_bounded(0.0, MAX_GAIN_PER_S, "1/s"), default=None,
                   help=f"Jacobian gain K, 1/s, 0-{MAX_GAIN_PER_S:g} (None: the sweep's best)")
    p.add_argument("--damping", type=_bounded(0.0, MAX_DAMPING, "", low_open=True), default=None,
                   help=f"Jacobian relative damping, > 0 and <= {MAX_DAMPING:g} (None: the sweep's best)")
    p.add_argument("--sweep", default=None,
                   help=f"the sweep the Jacobian's defaults come from (None: {artefacts.JACOBIAN_SWEEP})")
    p.add_argument("--policy", default=None,
                   help=f"policy checkpoint (.pt) for --controller policy (None: {artefacts.CHECKPOINTS['augmented']})")
    p.add_argument("--surrogate", default=None,
                   help="surrogate used as state estimator (None: the one the policy was trained through)")
    p.add_argument("--out", type=_output_file,
                   help="save the noise-free tip path (T x 3, mm) to this .npy (one reference only)")
    p.set_defaults(run=_track)

    p = sub.add_parser("docs", formatter_class=fmt,
                       help="redraw the marked tables of README.md and docs/ from figures/ (1 s)")
    p.add_argument("--check", action="store_true", help="change nothing; exit 1 if a table differs")
    p.set_defaults(run=_docs)

    p = sub.add_parser("info", formatter_class=fmt, help="describe a dataset file (1 s)")
    p.add_argument("path", help="dataset file (.npz)")
    p.set_defaults(run=_info)
    _add_study_commands(sub, CommandKit(formatter=fmt, output_folder=_output_folder, figures=figures,
                                        data_file=data_file, graph_options=_graph_options,
                                        graph_client=_graph_client))
    return parser


def _graph_options(p) -> None:
    """A study's --reuse and the options of its training's task graph (--scheduler, --workers)."""
    p.add_argument("--reuse", action="store_true",
                   help="keep each stored policy's runs whose checkpoint is unchanged (the runs are deterministic)")
    p.add_argument("--scheduler", type=_scheduler, default=None, metavar="ADDRESS",
                   help="with --train: a running Dask scheduler (tcp://host:8786) instead of a local cluster")
    p.add_argument("--workers", type=_int_range(0, MAX_THREADS), default=None,
                   help="with --train: local cluster workers, one torch thread each (default: one per core; 0: no "
                        "cluster, one task after another here)")


@dataclasses.dataclass(frozen=True)
class CommandKit:
    """What a study's command gets to build its parser like the package's own: the help formatter, the output
    folder type, the default figures folder and dataset file (absolute paths), graph_options(parser) (--reuse,
    --scheduler, --workers) and graph_client(args, flag) (the task graph's Dask client, or None to run here)."""

    formatter: type
    output_folder: object
    figures: str
    data_file: str
    graph_options: object
    graph_client: object


COMMANDS_GROUP = "tdcr_lite.commands"  # entry points: name = "module:add_command", add_command(subparsers, kit)


def _add_study_commands(sub, kit: CommandKit) -> None:
    """The commands that the studies beside the package (studies/) register as entry points of COMMANDS_GROUP.
    The package never imports a study: an installed study adds its command here; without one the command is
    simply absent."""
    from importlib.metadata import entry_points

    for point in sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name):
        try:
            add_command = point.load()
        except ImportError:  # the study is not installed beside this package (a wheel without studies/)
            continue
        add_command(sub, kit)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # recorded in the files a command writes
    from .train_policy import TrainingDiverged

    try:
        configure_threads(args.threads)
        show_progress()
        return args.run(args)
    except TrainingDiverged as exc:  # the input was valid, the run failed: exit 1, the checkpoints as they were
        print(f"tdcr-lite {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except (ValueError, FileNotFoundError) as exc:  # bad input: a clear message, not a traceback
        print(f"tdcr-lite {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder the user may not write, a full disk: the path and the reason
        where = exc.filename or "a file"
        print(f"tdcr-lite {args.command}: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 2 if isinstance(exc, (PermissionError, NotADirectoryError, IsADirectoryError)) else 1


if __name__ == "__main__":
    sys.exit(main())
