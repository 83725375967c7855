"""How much of Table I is the training seed: its rows over several training seeds, on the letters and beyond.

Table I compares one trained policy per row, one draw of its training seed. This study trains the rows the
paper's claims compare over the training seeds of ARMS (the initial weights, the window sampling and the
augmentation draws; the data, the session split and the surrogate stay), evaluates every policy on the robot on
each of TEST_SETS, and reports each arm's mean with a 95 % bootstrap interval over seeds, the ratios of
COMPARISONS with paired bootstrap intervals, and the rate of failed holds.

Chosen before any result of the study was seen, and not changed after:
- ARMS and their seeds. The augmented policy and Dataset Ref (the headline's pair): seeds 0-9. The measured poses
  unperturbed and the position-only policy: seeds 0-4. The augmented policy, Dataset Ref and the measured poses at
  the paper's N_p = 250: seeds 0-4, at the alpha seed tuning chose at N_p = 250 for their reference base
  (`config.PAPER_HORIZON`: an alpha tuned at N_p = 100 is not a fair one at N_p = 250), everything else as shipped;
  the headline's pair at N_p = 250 on every test set, and with seeds 5-9 too: added once seeds 0-4 had been
  measured, for N_p = 250 to become the shipped configuration (ten seeds of each of the pair), before any of them
  trained; every seed is reported. Seed 0 is Table I's checkpoint, seed 1 the ablation's second
  seed where it has one, seeds 0-2 at N_p = 250 seed tuning's candidates; the others are trained here, one stack per
  arm (`policy_stack.train_seeds`), each stack a task of `training_graph`. The other ablation rows (the commanded
  references perturbed, Dataset Ref with relative references, without h_t, through the memoryless surrogate, the
  augmented policy with relative references): seeds 0-2, each against the row it changes (COMPARISONS); added once
  the arms above had been measured, before any of their seeds was trained. The same five rows at N_p = 250 with
  `paper_horizon`'s alphas, seeds 0-2, each against the N_p = 250 row it changes: added once every arm above had
  been measured, before any of their seeds was trained. With three seeds a percentile bootstrap has ten distinct
  resamples: their intervals are rough.
- TEST_SETS: Table I's pairs (R, O, B, T and the line at 23 / 38 / 58 mm/s, the evaluation session and seed
  of Table I), for every arm; for the headline's pair also the same pairs on a second evaluation robot (another
  seed: other session physics and noise) and the held-out family (`studies.heldout`, 21 paths at the three speeds,
  Table I's evaluation robot). The other arms are not run on those two for cost: the family takes four times
  the letters' time (about 2.5 min per policy here).
- A failed hold: the position error at the end of the 8 s hold on the first pose above HOLD_FAILURE_MM.
- Intervals: the percentile bootstrap, BOOTSTRAP_RESAMPLES resamples with seed BOOTSTRAP_SEED. A mean's interval
  resamples seeds; a ratio's resamples the seeds of each arm and, jointly for both arms, the runs.

Every checkpoint of the study is tracked (`checkpoints.CHECKPOINTS`, named by `registry`) but those outside an
arm's `shipped` seeds, which keep that folder within `checkpoints.TRACKED_LIMIT_MB`: the stage re-evaluates every tracked one from a clean
checkout, and the stored runs stand for the others.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tdcr_lite import trajectories
from tdcr_lite.atomic import atomic_write, read_json, write_json
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import EVAL_SEED, repeats, track_many
from tdcr_lite.paper import artefacts, config
from tdcr_lite.paper.doc_tables import ratio_cell, seed_arm_table
from tdcr_lite.paper.sweeps import CHAOTIC_N_P
from tdcr_lite.paper.training import entry, shipped_surrogate, trained

from . import resumable, statistics as statistics_
from .checkpoints import entry as study_entry
from .policy_stack import stack_graph

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Arm:
    """One configuration over training seeds: a Table I or ablation entry, changes to its training
    configuration (PolicyTrainConfig fields), the training seeds, a label, the test sets it runs on, and the seeds
    whose checkpoints the checkout ships (None: all; the others' stored runs stand for them, `evaluate`)."""
    base: str
    seeds: tuple
    label: str
    changes: dict = field(default_factory=dict)
    test_sets: tuple = ("letters",)
    shipped: tuple | None = None

    def ships(self, seed: int) -> bool:
        return self.shipped is None or seed in self.shipped


ALL_SETS = ("letters", "letters_robot2", "family")


def paper_horizon(base: str) -> dict:
    """Arm.changes of `base` at the paper's N_p = 250 steps (5 s) with the alpha seed tuning chose there for its
    reference base (`config.PAPER_HORIZON`)."""
    tcfg = config.PAPER_HORIZON.applied(entry(base)[2])
    return {"horizon_steps": tcfg.horizon_steps, "action_weight": tcfg.action_weight}


SHORT_ALPHA_AT_250 = {"horizon_steps": config.PAPER_HORIZON.steps}  # alpha as shipped (tuned at N_p = 100)
ARMS = {
    "augmented": Arm("augmented", tuple(range(10)), "Ours (w/ augmentation)", test_sets=ALL_SETS,
                     shipped=tuple(range(8))),  # checkpoints.CHECKPOINTS within its limit
    "non_augmented": Arm("non_augmented", tuple(range(10)), "Dataset ref (w/o aug.)", test_sets=ALL_SETS,
                         shipped=tuple(range(8))),
    "measured_ref": Arm("measured_ref", tuple(range(5)), "measured poses, unperturbed"),
    "position_only": Arm("position_only", tuple(range(5)), "Ours (position only)"),
    "augmented_np250": Arm("augmented", tuple(range(10)), "Ours (w/ augmentation), N_p = 250",
                           paper_horizon("augmented"), ALL_SETS, shipped=tuple(range(5))),
    "non_augmented_np250": Arm("non_augmented", tuple(range(10)), "Dataset ref (w/o aug.), N_p = 250",
                               paper_horizon("non_augmented"), ALL_SETS, shipped=tuple(range(5))),
    "measured_ref_np250": Arm("measured_ref", tuple(range(5)), "measured poses, unperturbed, N_p = 250",
                              paper_horizon("measured_ref"), shipped=(0, 1, 2)),  # within the folder's limit
    # the same three at N_p = 250 with the alphas tuned at N_p = 100: how much the N_p = 250 verdicts rest on
    # alpha. Their stored runs stand; only the augmented seed 0 ships (Fig. 5's N_p = 250 sweep point).
    "augmented_np250_np100_alpha": Arm("augmented", tuple(range(5)), "Ours (w/ augmentation), N_p = 250, "
                                       "N_p = 100 alpha", SHORT_ALPHA_AT_250, shipped=(0,)),
    "non_augmented_np250_np100_alpha": Arm("non_augmented", tuple(range(5)), "Dataset ref (w/o aug.), N_p = 250, "
                                           "N_p = 100 alpha", SHORT_ALPHA_AT_250, shipped=()),
    "measured_ref_np250_np100_alpha": Arm("measured_ref", tuple(range(5)), "measured poses, unperturbed, N_p = 250, "
                                          "N_p = 100 alpha", SHORT_ALPHA_AT_250, shipped=()),
    # the other ablation rows, three seeds each (seed 0 is the ablation's checkpoint)
    "commanded_augmented": Arm("commanded_augmented", tuple(range(3)), "perturbed commanded references"),
    "non_augmented_relative": Arm("non_augmented_relative", tuple(range(3)), "Dataset ref, relative references"),
    "augmented_no_state": Arm("augmented_no_state", tuple(range(3)), "Ours without h_t as input"),
    "augmented_memoryless": Arm("augmented_memoryless", tuple(range(3)), "Ours through the memoryless surrogate"),
    "augmented_relative": Arm("augmented_relative", tuple(range(3)), "Ours, relative references"),
}
COMPARISONS = {  # name -> (numerator arm, denominator arm): position error ratios of the seed means
    "augmented_over_dataset_ref": ("augmented", "non_augmented"),
    "augmented_over_measured_ref": ("augmented", "measured_ref"),
    "position_only_over_augmented": ("position_only", "augmented"),
    "augmented_over_dataset_ref_np250": ("augmented_np250", "non_augmented_np250"),
    "augmented_over_measured_ref_np250": ("augmented_np250", "measured_ref_np250"),
    "augmented_np250_over_np100": ("augmented_np250", "augmented"),
    "augmented_over_dataset_ref_np250_np100_alpha": ("augmented_np250_np100_alpha", "non_augmented_np250_np100_alpha"),
    "commanded_augmented_over_augmented": ("commanded_augmented", "augmented"),
    "non_augmented_relative_over_dataset_ref": ("non_augmented_relative", "non_augmented"),
    "augmented_no_state_over_augmented": ("augmented_no_state", "augmented"),
    "augmented_memoryless_over_augmented": ("augmented_memoryless", "augmented"),
    "augmented_relative_over_augmented": ("augmented_relative", "augmented"),
}
# the same ablation rows at the paper's N_p = 250 with its alphas (`paper_horizon`), three seeds each, seed 0
# shipped, each against the N_p = 250 row it changes
ABLATION_ROWS = ("commanded_augmented", "non_augmented_relative", "augmented_no_state", "augmented_memoryless",
                 "augmented_relative")
ARMS |= {f"{name}_np250": replace(ARMS[name], label=f"{ARMS[name].label}, N_p = 250",
                                  changes=paper_horizon(ARMS[name].base), shipped=(0,)) for name in ABLATION_ROWS}
COMPARISONS |= {f"{ratio}_np250": (f"{a}_np250", f"{b}_np250") for ratio, (a, b) in list(COMPARISONS.items())
                if a in ABLATION_ROWS}
SECOND_EVAL_SEED = EVAL_SEED + 1
TEST_SETS = {  # name -> what it is
    "letters": "Table I's 15 pairs, Table I's evaluation robot",
    "letters_robot2": f"Table I's 15 pairs on a second evaluation robot (seed {SECOND_EVAL_SEED})",
    "family": "the held-out family's 63 pairs (figures/heldout.md), Table I's evaluation robot",
}
HOLD_FAILURE_MM = 20.0  # mm from the first pose at the end of the hold
BOOTSTRAP_RESAMPLES = statistics_.RESAMPLES
BOOTSTRAP_SEED = 0
INTERVAL = statistics_.INTERVAL  # percentiles: a 95 % interval
RUN_FIELDS = ("steps", "position_mm", "orientation_deg", "reach_position_mm")
# How far the study's stored runs repeat on another CPU. Run on torch's portable kernels and MKL's reproducible
# branch (`python benchmarks/seed_kernel_spread.py`), one run's position error on Table I's pairs moves from its
# stored value by up to RUN_SPREAD (relative) for the arms at N_p = 100, and by up to CHAOTIC_SPREAD for those
# trained at N_p >= 200 (the Fig. 5 sweep's chaotic points, `sweeps.CHAOTIC_N_P`), whose closed loops are chaotic
# on the robot: a 1e-16 difference grows over the 8 s hold of the first pose. Their seed means move far less
# (at most 9.2e-4 at N_p = 250, 1.6e-6 at N_p = 100). A number of an arm (its runs, its statistics, a ratio with
# it) repeats within TOLERANCE_FACTOR times its arm's spread (`relative_tolerance`).
RUN_SPREAD = 9.2e-5
CHAOTIC_SPREAD = 6.4e-2
TOLERANCE_FACTOR = 2.5


def chaotic_arm(arm: str) -> bool:
    """Whether an arm's policies train at an N_p whose closed loops are chaotic (CHAOTIC_SPREAD)."""
    return replace(entry(ARMS[arm].base)[2], **ARMS[arm].changes).horizon_steps >= min(CHAOTIC_N_P)


def spread_tolerance(chaotic: bool) -> float:
    """How far (relative) a stored run's number repeats on another CPU: TOLERANCE_FACTOR x the spread measured for
    a chaotic N_p or for N_p = 100."""
    return TOLERANCE_FACTOR * (CHAOTIC_SPREAD if chaotic else RUN_SPREAD)


def relative_tolerance(arm: str) -> float:
    """`spread_tolerance` of this arm's policies."""
    return spread_tolerance(chaotic_arm(arm))


def arms_of(key_path: tuple) -> tuple:
    """The arms a number of seeds.json (by its key path) comes from: a policy's runs ("policies", "<arm> seed
    <seed>", ...), an arm's statistics or a ratio's ("statistics", <set>, "arms" / "ratios", <name>, ...)."""
    if key_path[:1] == ("policies",) and len(key_path) > 1:
        return (key_path[1].rsplit(" seed ", 1)[0],)
    if key_path[:1] == ("statistics",) and len(key_path) > 3:
        kind, name = key_path[2], key_path[3]
        arms = (name,) if kind == "arms" else tuple(COMPARISONS.get(name, ())) if kind == "ratios" else ()
        return tuple(a for a in arms if a in ARMS)
    return ()


def stored_repeats(key_path: tuple, stored: float, live: float) -> bool:
    """`evaluation.repeats` for seeds.json, as `atomic.write_json` calls it: a number of an arm repeats within the
    loosest `relative_tolerance` of the arms it comes from; any other number exactly so."""
    return repeats(stored, live, max((relative_tolerance(a) for a in arms_of(key_path)), default=0.0))


def checkpoints() -> dict:
    """{(arm, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every policy of the study,
    named by `checkpoints.entry` (its shipped name where it has one, else its file in `checkpoints.CHECKPOINTS`)."""
    out = {}
    for arm, spec in ARMS.items():
        _, pcfg, tcfg, kind = entry(spec.base)
        for seed in spec.seeds:
            out[arm, seed] = study_entry(pcfg, replace(tcfg, seed=seed, **spec.changes), kind)
    return out


def stored_runs(figures=None) -> dict:
    """{"arm seed": {"sha256", "runs"}} stored in figures/seeds.json (default the repository's; {} when absent)."""
    path = Path(figures or artefacts.path(artefacts.FIGURES)) / "seeds.json"
    return read_json(path).get("policies", {}) if path.is_file() else {}


def training_graph(data_path=None, arms=None) -> dict:
    """The task graph (`retrain.training_graph`) of the study's policies that are not there yet (of `arms`, default
    all): one task per arm, a stack of its seeds, through the shipped surrogates as they are. A seed the checkout
    does not ship (`Arm.shipped`) trains only where no stored runs stand for it."""
    from tdcr_lite.paper.training import SURROGATES

    standing = stored_runs()
    todo = {f"{arm} seed {seed}": spec for (arm, seed), spec in checkpoints().items()
            if (arms is None or arm in arms) and not trained(spec[0], spec[2], spec[1])
            and (ARMS[arm].ships(seed) or f"{arm} seed {seed}" not in standing)}
    return stack_graph(data_path, policies=todo, trained_surrogates=SURROGATES)


def train(data_path=None, arms=None, client=None) -> dict:
    """Train (or resume) the study's policies that are not there yet: `training_graph` here, one task after
    another (client None), or on a Dask distributed client (`retrain.local_client`, or a running scheduler's)."""
    from tdcr_lite.paper.retrain import run

    return run(training_graph(data_path, arms), client)


def references(names) -> dict:
    """{test set: (references, evaluation seed)} of the named TEST_SETS (the family's take a minute: IK)."""
    from tdcr_lite.test_paths import references as family_references
    from .heldout import load_family

    letters = trajectories.test_references() if {"letters", "letters_robot2"} & set(names) else None  # built once
    out = {}
    for name in names:
        if name == "family":
            out[name] = (family_references(load_family()), EVAL_SEED)
        else:
            out[name] = (letters, SECOND_EVAL_SEED if name == "letters_robot2" else EVAL_SEED)
    return out


def run_dicts(controller, refs: list, eval_seed: int) -> list:
    return [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, **{f: getattr(r, f) for f in RUN_FIELDS}}
            for r in track_many(controller, refs, seed=eval_seed)]


def evaluate(done: dict | None = None, on_policy=None) -> dict:
    """Every policy of the study on every test set on the robot: {"arm seed": {"sha256": the checkpoint's weight
    digest, "runs": {set: [run dict]}}}. done: such a map from an earlier run; a policy whose digest is there
    unchanged keeps its runs (the runs are deterministic). on_policy(result so far) after each policy.
    A seed whose checkpoint the checkout does not ship (`Arm.shipped`) and is not there keeps its stored runs from
    done (`tdcr-lite seeds --train` rebuilds the checkpoint). FileNotFoundError, before anything runs, naming the
    policies not trained yet that have no such runs."""
    specs, out = checkpoints(), {}
    for (arm, seed), (path, pcfg, tcfg, _) in list(specs.items()):
        name = f"{arm} seed {seed}"
        if not ARMS[arm].ships(seed) and not artefacts.path(path).exists() and name in (done or {}):
            out[name] = done[name]  # its stored runs, measured from the digest they record
            del specs[arm, seed]
    missing = [str(path) for path, pcfg, tcfg, _ in specs.values() if not trained(path, tcfg, pcfg)]
    if missing:
        raise FileNotFoundError(f"{', '.join(missing)}: not trained yet (tdcr-lite seeds --train)")
    sets = references(sorted({s for arm in ARMS.values() for s in arm.test_sets}, key=list(TEST_SETS).index))
    models, arms = {}, {f"{arm} seed {seed}": (arm, kind) for (arm, seed), (*_, kind) in specs.items()}
    paths = {f"{arm} seed {seed}": artefacts.path(path) for (arm, seed), (path, *_) in specs.items()}

    def run(name, path):
        arm, kind = arms[name]
        if kind not in models:
            models[kind] = shipped_surrogate(kind)
        controller, t0 = load_controller(path, models[kind]), time.perf_counter()
        runs = {s: run_dicts(controller, *sets[s]) for s in ARMS[arm].test_sets}
        logger.info(f"  {name:28s} " + ", ".join(f"{s} {weighted(r):6.2f} mm" for s, r in runs.items())
            + f" ({time.perf_counter() - t0:.0f} s)")
        return {"runs": runs}

    def covers(name, stored):  # stored runs stand only where they are of the arm's test sets as they are now
        return set(stored["runs"]) == set(ARMS[arms[name][0]].test_sets)

    return resumable.evaluate_each(paths, run, done, on_policy, keep=covers, out=out)


def in_order(names, known) -> list:
    """names in the order of `known` (one of the module's dicts), then any others by name: a stored file keeps its
    keys sorted."""
    known = list(known)
    return sorted(names, key=lambda n: (known.index(n), "") if n in known else (len(known), n))


def by_test_set(evaluated: dict) -> dict:
    """{set: {arm: {seed: [run dict]}}} from `evaluate`'s map (keys "<arm> seed <seed>"), seeds in order."""
    out = {}
    for key, policy in evaluated.items():
        arm, seed = key.rsplit(" seed ", 1)
        for name, runs in policy["runs"].items():
            out.setdefault(name, {}).setdefault(arm, {})[int(seed)] = runs
    return {name: {arm: dict(sorted(out[name][arm].items())) for arm in in_order(out[name], ARMS)}
            for name in in_order(out, TEST_SETS)}


def weighted(runs: list, field: str = "position_mm", keep=None) -> float:
    """Step-weighted mean of a field over runs (Table I's average); keep: indices of the runs to use (repeats
    allowed, a bootstrap resample)."""
    index = range(len(runs)) if keep is None else keep
    return float(np.average([runs[i][field] for i in index], weights=[runs[i]["steps"] for i in index]))


def _groups(runs: list) -> dict:
    """{'23.0', '38.0', '58.0', 'average': indices of the runs in it}."""
    out = {str(s): [i for i, r in enumerate(runs) if r["speed_mm_s"] == s] for s in trajectories.SPEEDS_MM_S}
    out["average"] = list(range(len(runs)))
    return out


def arm_statistics(per_seed_runs: dict, rng) -> dict:
    """One arm on one test set, {seed: [run dict]}: each seed's error per speed and on average, the mean over
    seeds with its bootstrap interval, the failed holds."""
    seeds = sorted(per_seed_runs)
    groups = _groups(per_seed_runs[seeds[0]])
    draws = statistics_.resamples(rng, len(seeds))  # the same seeds resampled for every speed
    reach = np.array([[r["reach_position_mm"] for r in per_seed_runs[s]] for s in seeds])
    position = {}
    for key, idx in groups.items():
        v = np.array([weighted(per_seed_runs[s], keep=idx) for s in seeds])
        position[key] = {"per_seed": v.tolist(), "mean": float(v.mean()),
                         "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                         "interval": statistics_.mean_interval(v, draws)}
    return {"seeds": seeds, "position_mm": position, "failed_holds": int((reach > HOLD_FAILURE_MM).sum()),
            "runs": int(reach.size), "seeds_with_a_failed_hold": int((reach > HOLD_FAILURE_MM).any(1).sum())}


def ratio_statistics(numerator: dict, denominator: dict, rng, field: str = "position_mm") -> dict:
    """The ratio of two arms' seed means of one run field (position_mm, or orientation_deg) on one test set
    ({seed: [run dict]} each, the same runs in the same order), per speed and on average: {key: {point, interval}}.
    The interval resamples each arm's seeds and, jointly for both arms, the runs."""
    arms = [numerator, denominator]
    first = next(iter(numerator.values()))
    steps = np.array([r["steps"] for r in first], dtype=float)
    errors = [np.array([[r[field] for r in a[s]] for s in sorted(a)]) for a in arms]  # (S, runs)
    out = {}
    for key, idx in _groups(first).items():
        idx = np.asarray(idx)
        w_point = steps[idx]
        point = [float(((e[:, idx] * w_point).sum(-1) / w_point.sum()).mean()) for e in errors]
        runs = idx[statistics_.resamples(rng, len(idx))]  # the same runs for both arms
        w = steps[runs]  # (R, m)
        means = []
        for e in errors:
            per_seed = (e[:, runs] * w).sum(-1) / w.sum(-1)  # (S, R): each seed on the resampled runs
            pick = statistics_.resamples(rng, len(e))  # resampled seeds
            means.append(np.take_along_axis(per_seed.T, pick, 1).mean(1))
        out[key] = {"point": point[0] / point[1], "interval": statistics_.percentile_interval(means[0] / means[1])}
    return out


def bootstrap_rng(name: str):
    """The bootstrap's generator for one arm or ratio: seeded by BOOTSTRAP_SEED and the name, so that its interval
    does not depend on which other arms are there, or in which order."""
    return np.random.default_rng([BOOTSTRAP_SEED, *name.encode()])


def statistics(evaluated: dict, comparisons: dict | None = None) -> dict:
    """One test set, {arm: {seed: [run dict]}}: every arm's statistics (`arm_statistics`) and the ratios of
    `comparisons` (default COMPARISONS; those whose arms are both in `evaluated`)."""
    arms = {arm: arm_statistics(runs, bootstrap_rng(arm)) for arm, runs in evaluated.items() if runs}
    ratios = {name: ratio_statistics(evaluated[a], evaluated[b], bootstrap_rng(name))
              for name, (a, b) in (COMPARISONS if comparisons is None else comparisons).items() if a in arms and b in arms}
    return {"arms": arms, "ratios": ratios, "hold_failure_mm": HOLD_FAILURE_MM,
            "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                          "interval_percentiles": list(INTERVAL)}}


def markdown(report: dict) -> str:
    """The study as tables: per test set each arm's mean [95 % interval] per speed and the ratios, then each
    seed's average."""
    keys = [str(s) for s in trajectories.SPEEDS_MM_S] + ["average"]
    head = "| | " + " | ".join(f"{k} mm/s" if k != "average" else "average" for k in keys)
    lines = []
    for name in in_order(report["statistics"], TEST_SETS):
        stats = report["statistics"][name]
        lines += [f"## {report['test_sets'][name]}", "", "Position error (mm), mean over training seeds "
                  "[95 % bootstrap interval]:", "", *seed_arm_table(report, name)]
        lines += ["", "Ratios of the seed means [95 % paired bootstrap interval]:", "", head + " |",
                  "| --- |" + " --- |" * len(keys)]
        for ratio in in_order(stats["ratios"], COMPARISONS):
            r, (a, b) = stats["ratios"][ratio], report["comparisons"][ratio]
            lines.append(f"| {report['arms'][a]['label']} / {report['arms'][b]['label']} | "
                         + " | ".join(ratio_cell(r[k]) for k in keys) + " |")
        lines.append("")
    letters = report["statistics"]["letters"]["arms"]
    width = max(len(s["seeds"]) for s in letters.values())
    lines += ["## Each seed's step-weighted average on Table I's pairs (mm)", "",
              "| arm | " + " | ".join(f"seed {k}" for k in range(width)) + " |", "| --- |" + " --- |" * width]
    for arm in in_order(letters, ARMS):
        s = letters[arm]
        cells = dict(zip(s["seeds"], s["position_mm"]["average"]["per_seed"]))
        lines.append(f"| {report['arms'][arm]['label']} | "
                     + " | ".join(f"{cells[k]:.2f}" if k in cells else "-" for k in range(width)) + " |")
    lines += ["", f"A failed hold: more than {report['statistics']['letters']['hold_failure_mm']:g} mm from the first "
              "pose at the end of the 8 s hold."]
    return "\n".join(lines) + "\n"


PARTIAL = "seeds.partial.json"  # an interrupted evaluation's runs so far, in the output folder


def stage(out_dir=None, reuse: bool = False) -> dict:
    """Evaluate every policy of the study; write out_dir/seeds.{json,md} (default figures/). An interrupted run
    resumes from out_dir/seeds.partial.json; reuse also keeps each run stored in out_dir/seeds.json whose
    checkpoint is unchanged."""
    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    done = resumable.resume(out / PARTIAL, out / "seeds.json", reuse)
    evaluated = evaluate(done, on_policy=lambda so_far: write_json(out / PARTIAL, so_far))
    per_set = by_test_set(evaluated)
    report = {"command": "tdcr-lite seeds",
              "arms": {arm: {"base": a.base, "changes": a.changes, "seeds": list(a.seeds), "label": a.label}
                       for arm, a in ARMS.items()},
              "comparisons": {name: list(pair) for name, pair in COMPARISONS.items()},
              "test_sets": TEST_SETS,
              "checkpoints": {f"{arm} seed {seed}": str(spec[0]) for (arm, seed), spec in checkpoints().items()},
              "not_shipped": [f"{arm} seed {seed}" for arm, a in ARMS.items() for seed in a.seeds if not a.ships(seed)],
              "policies": evaluated,
              "statistics": {name: statistics(runs) for name, runs in per_set.items()}}
    write_json(out / "seeds.json", report, repeats=stored_repeats)
    with atomic_write(out / "seeds.md", "w") as f:
        f.write("# Training seeds: Table I's rows over training seeds (`tdcr-lite seeds`)\n\n"
                + markdown(read_json(out / "seeds.json")))
    resumable.finish(out / PARTIAL)
    return report
