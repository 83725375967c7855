"""Tuning that is fair to every arm: alpha (and the position-only policy's beta) chosen per arm as the mean over
training seeds, at the paper's N_p = 250 and at the shipped N_p = 100.

`tuning.py` chose alpha from one training seed per candidate, at N_p = 100, on the figure eight; the shipped
configuration's figure-eight error spans 6.55-20.38 mm over ten seeds (`figures/seeds.json`'s arms,
`research/amortisation.py`), so a one-seed choice is mostly that seed's draw, and Dataset Ref's curve was not
monotone. This study chooses alpha again, for the augmented policy and for Dataset Ref alike.

Chosen before any of its policies was trained or evaluated, and not changed after:
- N_p = 250 steps (`HORIZON_STEPS`), the paper's: at the shipped alpha it beat the shipped N_p = 100 on the
  figure eight over seeds (`research/amortisation.py`'s rule), so it is where the shipped configuration goes.
- ARMS: the augmented policy and Dataset Ref (every other field as shipped). The other unperturbed arms take
  Dataset Ref's alpha and the position-only policy the augmented one's, as the shipped configuration does.
- Then, once those alphas were chosen and before any of its candidates was trained: the position-only policy's beta
  (the motor-speed penalty, not in the paper, chosen at N_p = 100 from one seed: motion_weight_tuning.json), at
  N_p = 250 with the augmented policy's alpha chosen here (`config.PAPER_HORIZON`): the shipped 1e-4 and a factor
  10 either side (the one-seed grid's steps, `tuning.MOTION_WEIGHTS`), by the same seeds and criterion.
- GRID per arm (of FIELDS, its tuned field): for alpha the shipped value and one step of the tuning grid either side
  of it (`tuning.ACTION_WEIGHTS`, about a factor 3; for Dataset Ref, whose value is the grid's smallest above 0, a
  third of it: 0.0001235).
- SEEDS: 0, 1, 2 for every candidate.
- The criterion: the mean over SEEDS of the step-weighted position error on the tuning set at the three speeds,
  on the robot with Table I's protocol; the lowest wins. If a grid edge wins, the value EDGE_FACTOR beyond it is
  trained and measured as well (EDGE_EXTENSIONS; CANDIDATES is the grid with them), and the rule applied again.

Measured beside them once the choice was made, by the same criterion and seeds: the N_p = 100 configuration each arm
has (`config.SHIPPED_HORIZON`, the shipped one), so that the record shows what N_p = 250 changes on the tuning set.
The choice is `config.PAPER_HORIZON`, the seed study's N_p = 250 arms (their seeds 0-2 are the chosen candidates).

At the shipped N_p = 100 (SHIPPED_HORIZON_STEPS) the same rule, grid, seeds and criterion choose the shipped
configuration's values (`config.SHIPPED_HORIZON`; the record's "shipped_choice"), fixed before its candidates were
trained: each arm's grid is centred on the value one-seed tuning had chosen there (`tuning.py`), so the shipped
value's candidates are the seed study's N_p = 100 arms. The one-seed records stay as the screen over the whole grid.
"""
from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np

from tdcr_lite import trajectories, tuning_paths
from tdcr_lite.atomic import atomic_write, read_json, write_json
from tdcr_lite.deployment import load_controller
from tdcr_lite.evaluation import repeats, track_many
from tdcr_lite.paper import artefacts, config
from tdcr_lite.paper.training import entry, shipped_surrogate, trained

from . import resumable
from .checkpoints import entry as study_entry
from .policy_stack import stack_graph
from .seeds import spread_tolerance

logger = logging.getLogger(__name__)

HORIZON_STEPS = config.PAPER_HORIZON.steps  # N_p, steps: the paper's 250
SEEDS = (0, 1, 2)
FIELDS = {  # arm (a config.SHIPPED name) -> the PolicyTrainConfig field it tunes
    "augmented": "action_weight", "non_augmented": "action_weight",  # alpha of eq. (9)
    "position_only": "motion_weight",  # beta |a|^2, not in the paper
}
GRID = {  # arm -> candidates of its field, 1/(mm/s)^2, chosen before any was trained
    "augmented": (0.0003704, 0.001111, 0.003704),
    "non_augmented": (0.0001235, 0.0003704, 0.001111),
    "position_only": (1e-5, 1e-4, 1e-3),
}
EDGE_FACTOR = {"action_weight": 3.0, "motion_weight": 10.0}  # a grid step of each field
EDGE_EXTENSIONS = {"augmented": (0.0001235,), "non_augmented": (0.00004115,), "position_only": ()}  # what the edge
#   rule added, EDGE_FACTOR beyond the edge that won (`choose`'s at_edge; figures/seed_tuning.md)
CANDIDATES = {arm: tuple(sorted(GRID[arm] + EDGE_EXTENSIONS[arm])) for arm in GRID}
SHIPPED_HORIZON_STEPS = config.SHIPPED_HORIZON.steps  # N_p, steps: the shipped 100, where GRID is centred
SHIPPED_EDGE_EXTENSIONS = {arm: () for arm in GRID}  # none: no grid edge won at N_p = 100 (figures/seed_tuning.md)
SHIPPED_CANDIDATES = {arm: tuple(sorted(GRID[arm] + SHIPPED_EDGE_EXTENSIONS[arm])) for arm in GRID}
SYMBOLS = {"action_weight": "alpha", "motion_weight": "beta"}


def candidate_config(arm: str, value: float, seed: int):
    """The training configuration of a candidate: the shipped one of `arm` at N_p = HORIZON_STEPS with its field at
    value; a field after alpha (beta) at the alpha chosen for its reference base (`config.PAPER_HORIZON`)."""
    tcfg = entry(arm)[2]
    base = replace(tcfg, horizon_steps=HORIZON_STEPS) if FIELDS[arm] == "action_weight" else config.PAPER_HORIZON.applied(tcfg)
    return replace(base, seed=seed, **{FIELDS[arm]: value})
REPORT = "seed_tuning"  # figures/seed_tuning.{json,md}
PARTIAL = "seed_tuning.partial.json"


def checkpoints(arms=None, tuning_dir=artefacts.TUNING_DIR) -> dict:
    """{(arm, value, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every candidate (of
    `arms`, default all), named by `registry.checkpoint`: one that the seed study or a sweep ships is that
    checkpoint, the others train into tuning_dir."""
    return _entries(CANDIDATES, candidate_config, arms, tuning_dir)


def _entries(grid: dict, config_of, arms, tuning_dir) -> dict:
    """{(arm, value, seed): checkpoints entry} over grid {arm: values} and SEEDS, each trained with
    config_of(arm, value, seed) (of `arms`, default all of grid's)."""
    out = {}
    for arm in arms or grid:
        _, pcfg, _, kind = entry(arm)
        for value in grid[arm]:
            for seed in SEEDS:
                out[arm, value, seed] = study_entry(pcfg, config_of(arm, value, seed), kind, tuning_dir)
    return out


def shipped_config(arm: str, value: float, seed: int):
    """The training configuration of a candidate at the shipped N_p = 100: the arm's shipped one
    (`config.SHIPPED_HORIZON`) with its field at value and its seed set."""
    return replace(config.SHIPPED_HORIZON.applied(entry(arm)[2]), seed=seed, **{FIELDS[arm]: value})


def shipped_name(arm: str, value: float, seed: int) -> str:
    return f"{arm} N_p {SHIPPED_HORIZON_STEPS} {value:g} {seed}"


def shipped_checkpoints(arms=None, tuning_dir=artefacts.TUNING_DIR) -> dict:
    """{(arm, value, seed): (checkpoint, PolicyConfig, PolicyTrainConfig, surrogate kind)} of every candidate at the
    shipped N_p = 100 (SHIPPED_CANDIDATES over SEEDS): the shipped value's are the seed study's N_p = 100 arms, the
    others train into tuning_dir."""
    return _entries(SHIPPED_CANDIDATES, shipped_config, arms, tuning_dir)


def shipped_value(arm: str) -> float:
    """The value of the arm's tuned field in the shipped configuration (N_p = 100)."""
    return getattr(config.SHIPPED_HORIZON.applied(entry(arm)[2]), FIELDS[arm])


def reference_checkpoints() -> dict:
    """{(arm, seed): (checkpoint, ...)} of each arm's shipped N_p = 100 configuration (`config.SHIPPED_HORIZON`) over
    SEEDS: the seed study's N_p = 100 arms, the shipped value's candidates of `shipped_checkpoints`."""
    return {(arm, seed): spec for (arm, value, seed), spec in shipped_checkpoints().items()
            if value == shipped_value(arm)}


def reference_name(arm: str, seed: int) -> str:
    return shipped_name(arm, shipped_value(arm), seed)


def training_graph(data_path=None, arms=None, tuning_dir=artefacts.TUNING_DIR) -> dict:
    """The task graph (`retrain.training_graph`) of the candidates not trained yet: one stack of SEEDS per (arm,
    value), through the shipped surrogate as it is."""
    from tdcr_lite.paper.training import SURROGATES

    specs = {f"{arm} {SYMBOLS[FIELDS[arm]]} {value:g} seed {seed}": spec
             for (arm, value, seed), spec in checkpoints(arms, tuning_dir).items()}
    specs |= {f"{arm} N_p {SHIPPED_HORIZON_STEPS} {SYMBOLS[FIELDS[arm]]} {value:g} seed {seed}": spec
              for (arm, value, seed), spec in shipped_checkpoints(arms, tuning_dir).items()}
    todo = {name: spec for name, spec in specs.items() if not trained(spec[0], spec[2], spec[1])}
    return stack_graph(data_path, policies=todo, trained_surrogates=SURROGATES)


def train(data_path=None, arms=None, client=None) -> dict:
    """Train (or resume) the candidates not trained yet: `training_graph`, here one task after another (client
    None) or on a Dask distributed client."""
    from tdcr_lite.paper.retrain import run

    return run(training_graph(data_path, arms), client)


def tuning_references() -> list:
    """The tuning set at the three speeds (speeds outer): 9 references."""
    return [r for v in trajectories.SPEEDS_MM_S for r in tuning_paths.references(v)]


def evaluate(done: dict | None = None, on_policy=None, trained_only: bool = False) -> dict:
    """Every candidate on the tuning set at the three speeds, on the robot with Table I's protocol: {"arm value
    seed": {"sha256": its checkpoint's weight digest, "runs": [{trajectory, speed_mm_s, steps, position_mm,
    orientation_deg}]}}. done: such a map from an earlier run, kept where the digest is unchanged. A candidate of
    the tuning folder (artefacts.TUNING_DIR, not tracked) whose file is not there keeps its runs from done, measured
    from the digest they record (`tdcr-lite seed-tuning --train` rebuilds it).
    FileNotFoundError, before anything runs, naming the candidates not trained yet (trained_only: evaluate the
    trained ones and leave the others out, while a training still runs)."""
    specs = {f"{arm} {value:g} {seed}": spec for (arm, value, seed), spec in checkpoints().items()}
    specs |= {shipped_name(arm, value, seed): spec for (arm, value, seed), spec in shipped_checkpoints().items()}
    out = {name: done[name] for name, (path, *_) in specs.items()
           if str(path).startswith(artefacts.TUNING_DIR) and not artefacts.path(path).exists() and name in (done or {})}
    specs = {k: v for k, v in specs.items() if k not in out}
    missing = [str(path) for path, pcfg, tcfg, _ in specs.values() if not trained(path, tcfg, pcfg)]
    if missing and not trained_only:
        raise FileNotFoundError(f"{', '.join(missing)}: not trained yet (tdcr-lite seed-tuning --train)")
    specs = {k: v for k, v in specs.items() if str(v[0]) not in missing}
    refs, model = tuning_references(), shipped_surrogate()

    def run(name, path):
        runs = [{"trajectory": r.name, "speed_mm_s": r.speed_mm_s, "steps": r.steps, "position_mm": r.position_mm,
                 "orientation_deg": r.orientation_deg} for r in track_many(load_controller(path, model), refs)]
        logger.info(f"  {name}: {_weighted(runs):.2f} mm")
        return {"runs": runs}

    resumable.evaluate_each({name: artefacts.path(path) for name, (path, *_) in specs.items()}, run, done, on_policy,
                            out=out)
    if on_policy is not None:
        on_policy(out)  # the kept runs after the last new one too
    return out


def _weighted(runs: list, speed=None) -> float:
    """Step-weighted position error (mm) over the runs (of one speed, if given)."""
    rs = [r for r in runs if speed is None or r["speed_mm_s"] == speed]
    return float(np.average([r["position_mm"] for r in rs], weights=[r["steps"] for r in rs]))


def _over_seeds(runs_per_seed: list) -> dict:
    """{"per_seed": [mm], "mean": mm, "per_speed": {speed: seed-mean mm}} of one configuration's seeds' runs."""
    return {"per_seed": [_weighted(r) for r in runs_per_seed],
            "mean": float(np.mean([_weighted(r) for r in runs_per_seed])),
            "per_speed": {str(v): float(np.mean([_weighted(r, v) for r in runs_per_seed]))
                          for v in trajectories.SPEEDS_MM_S}}


def _lowest(evaluated: dict, candidates_by_arm: dict, name) -> dict:
    """Per arm whose candidates (name(arm, value, seed) over SEEDS) are all evaluated: {"field", "candidates": {value:
    `_over_seeds`}, "chosen": the value with the lowest seed mean, "at_edge": whether that is a grid edge}."""
    out = {}
    for arm, values in candidates_by_arm.items():
        if not all(name(arm, v, seed) in evaluated for v in values for seed in SEEDS):
            continue
        cands = {f"{v:g}": _over_seeds([evaluated[name(arm, v, seed)]["runs"] for seed in SEEDS]) for v in values}
        chosen = min(cands, key=lambda a: cands[a]["mean"])
        out[arm] = {"field": FIELDS[arm], "candidates": cands, "chosen": float(chosen),
                    "at_edge": chosen in (f"{values[0]:g}", f"{values[-1]:g}")}
    return out


def choose(evaluated: dict, candidates_by_arm=None) -> dict:
    """The choice at N_p = HORIZON_STEPS. Per arm: {"field": what it tunes (FIELDS), "candidates": {value:
    {"per_seed": [mm], "mean": mm, "per_speed": {speed: seed-mean mm}}}, "chosen": the value with the lowest seed
    mean, "at_edge": whether that is a grid edge (the rule then asks for the next value beyond it), "reference": the
    arm's shipped N_p = 100 configuration over the same seeds}. candidates_by_arm: {arm: values} (default
    CANDIDATES); an arm whose candidates are not all evaluated yet is left out."""
    out = _lowest(evaluated, candidates_by_arm or CANDIDATES, lambda arm, v, seed: f"{arm} {v:g} {seed}")
    for arm in out:
        if all(reference_name(arm, seed) in evaluated for seed in SEEDS):
            short = config.SHIPPED_HORIZON.applied(entry(arm)[2])
            out[arm]["reference"] = {"horizon_steps": short.horizon_steps, "alpha": short.action_weight,
                                     "value": getattr(short, FIELDS[arm]),
                                     **_over_seeds([evaluated[reference_name(arm, seed)]["runs"] for seed in SEEDS])}
    return out


def choose_shipped(evaluated: dict, candidates_by_arm=None) -> dict:
    """The same rule at the shipped N_p = 100 (SHIPPED_CANDIDATES, default): the record the shipped alphas and beta
    rest on (`config.SHIPPED_HORIZON`). Per arm as `choose`, without a reference."""
    return _lowest(evaluated, candidates_by_arm or SHIPPED_CANDIDATES, shipped_name)


def chaotic(key_path: tuple) -> bool:
    """Whether a number of seed_tuning.json (by its key path) comes from the N_p = 250 candidates, whose closed loops
    are chaotic (`seeds.CHAOTIC_SPREAD`), rather than the N_p = 100 ones (the references and "shipped_choice")."""
    if key_path[:1] == ("policies",) and len(key_path) > 1:
        return not key_path[1].startswith(tuple(f"{arm} N_p " for arm in FIELDS))
    return key_path[:1] == ("choice",) and "reference" not in key_path


def stored_repeats(key_path: tuple, stored: float, live: float) -> bool:
    """`evaluation.repeats` for seed_tuning.json, as `atomic.write_json` calls it: a run's number or statistic
    ("policies", "choice", "shipped_choice") within `seeds.spread_tolerance` (the chaotic one for the N_p = 250
    candidates, `chaotic`), any other number exactly so."""
    runs = key_path[:1] in (("policies",), ("choice",), ("shipped_choice",))
    return repeats(stored, live, spread_tolerance(chaotic(key_path)) if runs else 0.0)


def _symbol(r: dict) -> str:
    return SYMBOLS[r.get("field", "action_weight")]


def _rows(arm: str, r: dict, speeds: list, label=None) -> list:
    """The table rows of one arm's candidates (the chosen in bold)."""
    out = []
    for value, c in sorted(r["candidates"].items(), key=lambda item: float(item[0])):  # JSON sorts them as text
        mark = "**" if float(value) == r["chosen"] else ""
        out.append(f"| {label or arm} | {mark}{_symbol(r)} {value}{mark} | " + ", ".join(f"{x:.2f}" for x in c["per_seed"])
                   + f" | {mark}{c['mean']:.2f}{mark} | " + " | ".join(f"{c['per_speed'][s]:.2f}" for s in speeds) + " |")
    return out


def _choices(choice: dict) -> list:
    return [f"- {arm}: {_symbol(r)} {r['chosen']:g}" + (" (a grid edge: the next value beyond it is to be measured)"
                                                        if r["at_edge"] else "") for arm, r in choice.items()]


def markdown(report: dict) -> str:
    """The study's tables from its stored report: the choice at N_p = HORIZON_STEPS and, where the report holds it,
    at the shipped N_p (its "shipped_choice")."""
    speeds = [str(float(v)) for v in trajectories.SPEEDS_MM_S]
    head = ["| arm | alpha or beta | per seed | mean | " + " | ".join(f"{s[:-2]} mm/s" for s in speeds) + " |",
            "| --- | --- | --- | --- | " + " | ".join("---" for _ in speeds) + " |"]
    lines = ["# alpha (the position-only policy's beta) over training seeds, on the tuning set (`tdcr-lite "
             "seed-tuning`)",
             "", f"Tuning set: {', '.join(report['tuning_set'])} at {' / '.join(s[:-2] for s in speeds)} mm/s, on the "
             f"robot. Seeds {', '.join(map(str, report['seeds']))}. Position error, mm, step-weighted; the seed mean "
             "decides.", "", f"## At the paper's N_p = {HORIZON_STEPS} (`config.PAPER_HORIZON`)", "", *head]
    for arm, r in report["choice"].items():
        lines += _rows(arm, r, speeds)
    for arm, r in report["choice"].items():
        if "reference" in r:
            ref = r["reference"]
            lines.append(f"| {arm}, N_p = {ref['horizon_steps']} | {_symbol(r)} {ref.get('value', ref['alpha']):g} | "
                         + ", ".join(f"{x:.2f}" for x in ref["per_seed"]) + f" | {ref['mean']:.2f} | "
                         + " | ".join(f"{ref['per_speed'][s]:.2f}" for s in speeds) + " |")
    lines += ["", *_choices(report["choice"])]
    if "shipped_choice" in report:
        lines += ["", f"## At the shipped N_p = {SHIPPED_HORIZON_STEPS} (the shipped alphas and beta)", "", *head]
        for arm, r in report["shipped_choice"].items():
            lines += _rows(arm, r, speeds)
        lines += ["", *_choices(report["shipped_choice"])]
    return "\n".join(lines) + "\n"


def stage(out_dir=None, reuse: bool = False) -> dict:
    """Evaluate every candidate, choose per arm, write out_dir/seed_tuning.{json,md} (default figures/). Resumes from
    out_dir/seed_tuning.partial.json; reuse keeps each stored candidate's runs whose checkpoint is unchanged."""
    out = Path(out_dir or artefacts.path(artefacts.FIGURES))
    done = resumable.resume(out / PARTIAL, out / f"{REPORT}.json", reuse)
    evaluated = evaluate(done, on_policy=lambda so_far: write_json(out / PARTIAL, so_far))
    report = {"command": "tdcr-lite seed-tuning", "horizon_steps": HORIZON_STEPS, "seeds": list(SEEDS),
              "fields": FIELDS, "values": {arm: list(a) for arm, a in CANDIDATES.items()},
              "tuning_set": list(tuning_paths.TUNING_SET),
              "checkpoints": {f"{arm} {value:g} {seed}": str(spec[0])
                              for (arm, value, seed), spec in checkpoints().items()},
              "shipped_horizon_steps": SHIPPED_HORIZON_STEPS,
              "shipped_values": {arm: list(a) for arm, a in SHIPPED_CANDIDATES.items()},
              "shipped_checkpoints": {shipped_name(*key): str(spec[0]) for key, spec in shipped_checkpoints().items()},
              "policies": evaluated, "choice": choose(evaluated), "shipped_choice": choose_shipped(evaluated)}
    write_json(out / f"{REPORT}.json", report, repeats=stored_repeats)
    with atomic_write(out / f"{REPORT}.md", "w") as f:
        f.write(markdown(read_json(out / f"{REPORT}.json")))
    resumable.finish(out / PARTIAL)
    return report

