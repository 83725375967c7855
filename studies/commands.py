"""The studies' commands: each `add_*` adds one subcommand to `tdcr-lite` (an entry point of the group
`tdcr_lite.cli.COMMANDS_GROUP` in pyproject.toml), given the command line's CommandKit. Each command reads the
stored files and the dataset it needs before its work, so a missing or damaged one is named at once."""
from __future__ import annotations

from pathlib import Path

from tdcr_lite import data
from tdcr_lite.atomic import read_json


def _study(sub, kit, name: str, run, help_: str, first: tuple):
    """A study's parser: its one preparing flag (first: (flag, help)), the dataset that flag needs and the folder
    of <name>.json and <name>.md."""
    p = sub.add_parser(name, formatter_class=kit.formatter, help=help_)
    p.add_argument(first[0], action="store_true", help=first[1])
    p.add_argument("--data", default=kit.data_file, help=f"dataset file (.npz), for {first[0]}")
    p.add_argument("--out", type=kit.output_folder, default=kit.figures, help=f"folder of {name}.json and {name}.md")
    p.set_defaults(run=lambda args: run(args, kit))
    return p


def _train_if_asked(args, kit, train) -> None:
    """A study's --train: train(client) on the task graph's client; --scheduler and --workers need --train."""
    if args.train:
        with kit.graph_client(args, "--train") as client:
            train(client)
    elif args.scheduler or args.workers is not None:
        raise ValueError("--scheduler and --workers run the training's task graph: they need --train")


# ------------------------------------------------------------------ tdcr-lite seeds
def add_seeds(sub, kit) -> None:
    p = _study(sub, kit, "seeds", seeds, "Table I's rows over training seeds (the augmented policy and Dataset Ref "
               "ten each, on the letters, a second robot and the held-out family; five each of the others, N_p = 250 "
               "too): means with bootstrap intervals, ratios, failed holds, where augmentation pays (about 2 h)",
               ("--train", "train the seeds that are not there first, one stack per arm (resumable)"))
    kit.graph_options(p)


def seeds(args, kit) -> int:
    from . import breakdown, heldout, seeds as study

    data.load(args.data)  # the breakdown reads it and the family after the evaluation: a bad file is named now
    heldout.load_family()
    _train_if_asked(args, kit, lambda c: study.train(args.data, client=c))
    report = study.stage(args.out, reuse=args.reuse)
    breakdown.stage(args.out, args.data)
    ratio = report["statistics"]["letters"]["ratios"]["augmented_over_dataset_ref"]["average"]
    print(f"wrote {Path(args.out) / 'seeds.json'} and seeds.md: augmented / Dataset ref {ratio['point']:.2f} "
          f"[{ratio['interval'][0]:.2f}, {ratio['interval'][1]:.2f}] on average")
    return 0


# ------------------------------------------------------------------ tdcr-lite diversity
def add_diversity(sub, kit) -> None:
    p = sub.add_parser("diversity", formatter_class=kit.formatter,
                       help="when augmentation pays: the augmented policy and Dataset Ref, three seeds each, trained "
                            "on two narrower datasets (circles only; a third of the sessions) beside the shipped one, "
                            "on the letters and the held-out family (--train: about 30 min on 2 cores; then 20 min)")
    p.add_argument("--train", action="store_true",
                   help="collect the narrower datasets, train their surrogates and policies where missing (resumable)")
    p.add_argument("--out", type=kit.output_folder, default=kit.figures, help="folder of diversity.json and diversity.md")
    p.set_defaults(run=lambda args: diversity(args, kit))
    kit.graph_options(p)


def diversity(args, kit) -> int:
    from . import diversity as study

    _train_if_asked(args, kit, lambda c: study.train(client=c))
    study.stage(args.out, reuse=args.reuse)
    print(f"wrote {Path(args.out) / 'diversity.json'} and diversity.md")
    return 0


# ------------------------------------------------------------------ tdcr-lite seed-tuning
def add_seed_tuning(sub, kit) -> None:
    p = _study(sub, kit, "seed-tuning", seed_tuning, "alpha chosen again for the augmented policy and Dataset Ref, "
               "and the position-only policy's beta, as the mean over three training seeds, at N_p = 250 and at the "
               "shipped N_p = 100, on the tuning set (about 6 min; --train: 44 untracked policies, about 3 h on 2 "
               "cores, estimated from its stacks)",
               ("--train", "train the candidates that are not there first, one stack per (arm, value) (resumable)"))
    kit.graph_options(p)


def seed_tuning(args, kit) -> int:
    from . import seed_tuning as study

    _train_if_asked(args, kit, lambda c: study.train(args.data, client=c))
    report = study.stage(args.out, reuse=args.reuse)
    for arm, r in report["choice"].items():
        mean = r["candidates"][f"{r['chosen']:g}"]["mean"]
        print(f"{arm}: {study.SYMBOLS[r['field']]} {r['chosen']:g}, {mean:.2f} mm on the tuning set"
              + (" (a grid edge)" if r["at_edge"] else ""))
    print(f"wrote {Path(args.out) / 'seed_tuning.json'} and seed_tuning.md")
    return 0


# ------------------------------------------------------------------ tdcr-lite claims
def add_claims(sub, kit) -> None:
    p = sub.add_parser("claims", formatter_class=kit.formatter,
                       help="the paper's claims table, a verdict per claim by one written rule, from the stored "
                            "files (seeds.json, table1.json, sweeps.json); redraws it in README.md and docs/ (2 s)")
    p.add_argument("--out", type=kit.output_folder, default=kit.figures,
                   help="folder of the stored files it reads, and of claims.json and claims.md")
    p.set_defaults(run=claims)


def claims(args) -> int:
    from tdcr_lite.paper import artefacts, doc_tables

    from . import claims as study

    rows = study.stage(args.out)
    for r in rows:
        print(f"{study.verdict_cell(r).replace('**', ''):32s} {r['claim']}")
    print(f"wrote {Path(args.out) / 'claims.json'} and claims.md")
    if Path(args.out).resolve() == artefacts.path(artefacts.FIGURES).resolve():
        for doc in doc_tables.update():
            print(f"redrew the tables of {doc}")
    return 0


# ------------------------------------------------------------------ tdcr-lite heldout
def add_heldout(sub, kit) -> None:
    p = _study(sub, kit, "heldout", heldout, "Table I on a held-out family of 21 paths (letters, digits, polygons, "
               "spirals, strokes) beside the letters, on the robot (about 10 min)",
               ("--place", "place the family again (seeded, against the dataset's paths) and store it first"))
    p.add_argument("--reuse", action="store_true", help="keep each stored controller's runs whose settings or "
                   "checkpoint and family file are unchanged (the runs are deterministic)")


def heldout(args, kit) -> int:
    from . import heldout as study

    read_json(Path(args.out) / "table1.json")  # the letters' rows beside the family's: named now, not after the runs
    if args.place:
        data.load(args.data)
        print(f"wrote {study.make_family(data_path=args.data)}")
    report = study.stage(args.out, reuse=args.reuse)
    for where, r in report["ratios"].items():
        print(f"{where}: augmented / Dataset ref {r['average']['augmented_over_dataset_ref']:.2f}, augmented / best "
              f"Jacobian {r['average']['augmented_over_best_jacobian']:.2f} on average")
    print(f"wrote {Path(args.out) / 'heldout.json'} and heldout.md")
    return 0


# ------------------------------------------------------------------ tdcr-lite oracle
def add_oracle(sub, kit) -> None:
    p = sub.add_parser("oracle", formatter_class=kit.formatter,
                       help="the floor: MPPI through exact copies of the true robot on the 15 pairs (privileged), "
                            "and the same planner through the surrogate (about 30 min; 40 with --tune)")
    p.add_argument("--what", choices=("all", "floor", "surrogate"), default="all",
                   help="the oracle's floor (oracle.json), the surrogate MPC (surrogate_mpc.json, its settings "
                        "chosen on the figure eight), or both")
    p.add_argument("--out", type=kit.output_folder, default=kit.figures,
                   help="folder of oracle.json, oracle_tuning.json, surrogate_mpc.json and table1.json")
    p.add_argument("--tune", action="store_true", help="choose the oracle's settings on the figure eight first")
    p.add_argument("--reuse", action="store_true",
                   help="keep each stored oracle run whose settings are unchanged (the runs are deterministic)")
    p.set_defaults(run=oracle)


def oracle(args) -> int:
    """Its stored inputs read first (table1.json, a stored tuning), then the floor and the surrogate MPC as --what
    asks."""
    from . import oracle_floor as study

    out = Path(args.out)
    read_json(out / "table1.json")  # the floor's multiples need it: named now, not after the runs
    tuning = out / "oracle_tuning.json"
    floor = args.what in ("floor", "all")
    stored = study.read_tuning(tuning) if floor and not args.tune and tuning.is_file() else None
    if floor:
        tuned = stored or study.tune(out, reuse=args.reuse)
        report = study.stage(out, tuned=tuned, reuse=args.reuse)
        print(f"wrote {out / 'oracle.json'}: floor {report['runs']['chosen']['summary']['average']['position_mm']:.2f} mm")
    if args.what in ("surrogate", "all"):
        report = study.surrogate_stage(out)
        print(f"wrote {out / 'surrogate_mpc.json'}: surrogate MPC "
              f"{report['chosen']['summary']['average']['position_mm']:.2f} mm")
    return 0


# ------------------------------------------------------------------ tdcr-lite tune-policy
def add_tune_policy(sub, kit) -> None:
    p = sub.add_parser("tune-policy", formatter_class=kit.formatter,
                       help="choose alpha, N_p, the position-only beta and the augmentation's amplitudes and mask "
                            "on the tuning trajectory (resumes; about 30 policies, 1-2 h)")
    p.add_argument("--what", choices=("all", "alpha", "alpha_dataset_ref", "horizon", "motion", "orientation",
                                      "position", "mask"),
                   default="all", help="which choice (all: in that order); each writes its figures/*_tuning.json")
    p.add_argument("--data", default=kit.data_file, help="dataset file (.npz)")
    p.add_argument("--out", type=kit.output_folder, default=kit.figures, help="output folder")
    p.set_defaults(run=tune_policy)


def tune_policy(args) -> int:
    """The dataset and the stored records read first, then each tuning step in order."""
    from .tuning import RECORDS, SEED_TUNED, TUNINGS, shipped_choices

    steps = list(TUNINGS) if args.what == "all" else [args.what]
    data.load(args.data, min_sessions=data.MIN_TRAINING_SESSIONS)  # before any training: a bad file is named now
    for what in steps:
        record = Path(args.out) / f"{RECORDS[what]}_tuning.json"
        if record.exists():
            read_json(record)
    for what in steps:
        report = TUNINGS[what](data_path=args.data, out_dir=args.out)
        field, shipped = shipped_choices()[RECORDS[what]]
        over_seeds = ", chosen over seeds by tdcr-lite seed-tuning" if RECORDS[what] in SEED_TUNED else ""
        print(f"{what}: best {field} {report['best_' + field]:g} (config ships {shipped:g}{over_seeds})")
    return 0
