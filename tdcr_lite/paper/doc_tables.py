"""The tables of README.md and docs/, drawn from the stored files the main job and the studies write.

A table in a markdown file is generated when the line above it is a marker, `<!-- table: NAME -->`, with NAME one
of TABLES: `update` redraws every marked table from `figures/` (`tdcr-lite docs`), and `stale` lists those that
differ (`tdcr-lite docs --check`, and a test). So a number in a documentation table is the stored one, and a
retrain's new numbers reach the docs by one command.
"""
from __future__ import annotations

import re
from pathlib import Path

from .. import trajectories
from ..atomic import StoredFileError, read_json
from . import artefacts
from .table1 import PAPER_TABLE1, ROW_LABELS

MARKER = re.compile(r"^<!-- table: ([\w\-]+) -->$")
SPEEDS = tuple(str(float(v)) for v in trajectories.SPEEDS_MM_S)  # the stored files' keys: "23.0", ...
KEYS = (*SPEEDS, "average")
SPEED_HEADS = tuple(f"{v:g} mm/s" for v in trajectories.SPEEDS_MM_S)
DOCS = ("README.md", "docs/results.md", "docs/tuning.md", "docs/method.md", "docs/findings.md")  # the files whose
#   marked tables `update` redraws


class _Stored(dict):
    """A stored file's JSON object whose missing key raises StoredFileError naming the file and the key: a file of
    another kind is named, not met as a bare KeyError."""

    def __init__(self, tree: dict, where: str):
        super().__init__(tree)
        self.where = where

    def __getitem__(self, key):
        try:
            value = super().__getitem__(key)
        except KeyError:
            raise StoredFileError(f"{self.where}: has no {key!r}; expected the file its command writes (restore it "
                                  "with git checkout, or rerun that command)") from None
        return _Stored(value, f"{self.where}[{key!r}]") if isinstance(value, dict) else value


def _stored(name: str, figures=None) -> dict:
    path = artefacts.path(figures or artefacts.FIGURES) / name
    tree = read_json(path)
    if not isinstance(tree, dict):
        raise StoredFileError(f"{path}: holds a JSON {type(tree).__name__}; expected the object its command writes")
    return _Stored(tree, str(path))


def _table(head: list, rows: list) -> list:
    """Markdown table lines (an empty header cell written '| |')."""
    return [("| " + " | ".join(head) + " |").replace("|  |", "| |"), "|" + " --- |" * len(head)] + [
        "| " + " | ".join(r) + " |" for r in rows]


def _pose(summary: dict, ori_digits: int = 1) -> list:
    """'position / orientation' per speed and the average, mm / deg."""
    return [f"{summary[k]['position_mm']:.2f} / {summary[k]['orientation_deg']:.{ori_digits}f}" for k in KEYS]


def table1(figures=None, planners: bool = False) -> list:
    """Table I: every controller's position / orientation error per speed and the average beside the paper's
    average; with planners, the surrogate MPC's and the floor's rows under them."""
    rows = _stored("table1.json", figures)["rows"]
    out = []
    for name, label in ROW_LABELS.items():
        paper = PAPER_TABLE1.get(name)
        paper_cell = "-"
        if paper is not None:  # the paper's average: position mm / orientation deg (none for position-only)
            paper_cell = f"{paper[3][0]:.2f} / " + ("-" if paper[3][1] is None else f"{paper[3][1]:.1f}")
        out.append([label, *_pose(rows[name]), paper_cell])
    if planners:
        mpc = _stored("surrogate_mpc.json", figures)["chosen"]["summary"]
        floor = _stored("oracle.json", figures)["runs"]["chosen"]["summary"]
        out.append(["the same planner through the learned surrogate (deployable)", *_pose(mpc), "-"])
        out.append(["the floor: an oracle planning through copies of the true robot (privileged)", *_pose(floor), "-"])
    return _table(["method", *SPEED_HEADS, "average", "paper, average"], out)


def cell(s: dict) -> str:
    """A seed mean and its 95 % interval: 'mean [low, high]'."""
    return f"{s['mean']:.2f} [{s['interval'][0]:.2f}, {s['interval'][1]:.2f}]"


def ratio_cell(r: dict) -> str:
    """A ratio of seed means and its 95 % interval: 'point [low, high]'."""
    return f"{r['point']:.2f} [{r['interval'][0]:.2f}, {r['interval'][1]:.2f}]"


SEED_ARM_ROWS = ("augmented", "non_augmented", "measured_ref", "position_only", "augmented_np250",
                 "non_augmented_np250", "measured_ref_np250", "augmented_np250_np100_alpha",
                 "non_augmented_np250_np100_alpha", "measured_ref_np250_np100_alpha", "commanded_augmented",
                 "non_augmented_relative", "augmented_no_state", "augmented_memoryless", "augmented_relative",
                 "commanded_augmented_np250", "non_augmented_relative_np250", "augmented_no_state_np250",
                 "augmented_memoryless_np250", "augmented_relative_np250")  # the seed study's arms in its order
#   (studies/seeds.py's ARMS, tested): seeds.json stores them by name


def seed_arms(figures=None) -> list:
    """The seed study on Table I's pairs (`seed_arm_table`)."""
    return seed_arm_table(_stored("seeds.json", figures))


def seed_arm_table(report: dict, test_set: str = "letters") -> list:
    """The seed study on one test set, from its report: each arm's mean [95 % interval] per speed, its seeds, its
    failed holds. The one renderer of this table: the docs and figures/seeds.md show it."""
    arms = report["statistics"][test_set]["arms"]
    out = []
    for arm in (a for a in SEED_ARM_ROWS if a in arms):
        s = arms[arm]
        failed = f"{s['failed_holds']} of {s['runs']}"
        if s["failed_holds"]:
            n = s["seeds_with_a_failed_hold"]
            failed += f" ({n} seed{'s' if n != 1 else ''})"
        out.append([report["arms"][arm]["label"], *(cell(s["position_mm"][k]) for k in KEYS),
                    str(len(s["seeds"])), failed])
    return _table(["", *SPEED_HEADS, "average", "seeds", "runs with a failed hold"], out)


RATIO_LABELS = {  # studies.seeds.COMPARISONS name -> the row's label in the docs
    "augmented_over_dataset_ref": "augmented / Dataset ref, N_p = 100",
    "augmented_over_dataset_ref_np250": "augmented / Dataset ref, N_p = 250",
    "augmented_over_measured_ref": "augmented / measured poses unperturbed, N_p = 100",
    "augmented_over_measured_ref_np250": "augmented / measured poses unperturbed, N_p = 250",
    "position_only_over_augmented": "position-only / augmented",
    "augmented_np250_over_np100": "augmented at N_p = 250 / at N_p = 100",
    "augmented_over_dataset_ref_np250_np100_alpha": "augmented / Dataset ref, N_p = 250 at the N_p = 100 alphas",
}
ABLATION_RATIO_LABELS = {  # the other ablation rows' ratios, each at both N_p (studies.seeds.ABLATION_ROWS)
    "commanded_augmented_over_augmented": "perturbed commanded references / augmented",
    "non_augmented_relative_over_dataset_ref": "Dataset ref with relative references / Dataset ref",
    "augmented_no_state_over_augmented": "without h_t / augmented",
    "augmented_memoryless_over_augmented": "through the memoryless surrogate / augmented",
    "augmented_relative_over_augmented": "relative references / augmented",
}
RATIO_LABELS |= {f"{name}{suffix}": f"{label}, N_p = {n_p}" for suffix, n_p in (("", 100), ("_np250", 250))
                 for name, label in ABLATION_RATIO_LABELS.items()}


def seed_ratios(figures=None) -> list:
    """The seed study's ratios of seed means [95 % paired interval], average, on each test set where measured."""
    stats = _stored("seeds.json", figures)["statistics"]
    sets = ("letters", "letters_robot2", "family")
    out = [[label, *(ratio_cell(stats[t]["ratios"][name]["average"]) if name in stats[t]["ratios"] else "-"
                     for t in sets)]
           for name, label in RATIO_LABELS.items() if name in stats["letters"]["ratios"]]
    return _table(["", "Table I's pairs", "second robot", "held-out family"], out)


DIVERSITY_LABELS = {"shipped": "shipped", "circles": "circles only", "third_of_sessions": "a third of the sessions"}


def diversity(figures=None) -> list:
    """The data-diversity study: per dataset, each arm's mean and the ratio [95 % interval], average, on the
    letters and on the held-out family."""
    stats = _stored("diversity.json", figures)["statistics"]
    out = []
    for name, label in DIVERSITY_LABELS.items():
        row = [label]
        for test_set in ("letters", "family"):
            s = stats[test_set]
            row += [cell(s["arms"][f"{name} {arm}"]["position_mm"]["average"])
                    for arm in ("augmented", "non_augmented")]
            row.append(ratio_cell(s["ratios"][name]["average"]))
        out.append(row)
    return _table(["dataset", "letters: augmented", "Dataset ref", "ratio", "family: augmented", "Dataset ref",
                   "ratio"], out)


HELDOUT_ROWS = ("augmented", "non_augmented", "position_only", "jacobian_hybrid", "jacobian_hybrid_position",
                "jacobian_per_speed_position")  # the rows the docs show (every one: figures/heldout.md)


def heldout(figures=None) -> list:
    """The held-out family at the shipped seed: position error per speed and the average, the letters' average
    beside it, and the augmented policy's ratios."""
    report = _stored("heldout.json", figures)
    rows = [[ROW_LABELS[n], *(f"{report['rows'][n]['family'][k]['position_mm']:.2f}" for k in KEYS),
             f"{report['rows'][n]['letters']['average']['position_mm']:.2f}"] for n in HELDOUT_ROWS]
    for name, label in (("augmented_over_dataset_ref", "augmented / Dataset ref"),
                        ("augmented_over_best_jacobian", "augmented / best Jacobian")):
        rows.append([label, *(f"{report['ratios']['family'][k][name]:.2f}" for k in KEYS),
                     f"{report['ratios']['letters']['average'][name]:.2f}"])
    return _table(["", *SPEED_HEADS, "average", "the letters (Table I)"], rows)


def start(figures=None) -> list:
    """The start: how close each controller comes and when, where it is after the hold and after 16 s, and its
    error over the first 2 s after a 20 mm offset."""
    report = _stored("start.json", figures)
    rows = [[ROW_LABELS[n], f"{c['closest_mm']:.1f} at {c['closest_at_s']:.1f}", f"{c['error_at_hold_s_mm']:.1f}",
             f"{c['final_error_mm']:.1f}", f"{c['offset_recovery_mean_mm']:.1f}"]
            for n, c in report["controllers"].items()]
    return _table(["controller", "closest (mm, at s)", "at the end of the 8 s hold (mm)", "after 16 s (mm)",
                   "first 2 s after a 20 mm offset (mm)"], rows)


def floor(figures=None) -> list:
    """The floor (the oracle) per speed, and every controller's position error as a multiple of it."""
    report = _stored("oracle.json", figures)
    rows = [["the floor (oracle), mm / deg", *_pose(report["runs"]["chosen"]["summary"], 2)]]
    rows += [[f"{ROW_LABELS[n]}, x the floor", *(f"{m[k]:.2f}" for k in KEYS)]
             for n, m in report["multiples_of_the_floor"].items()]
    return _table(["", *SPEED_HEADS, "average"], rows)


def surrogate_mpc(figures=None) -> list:
    """The same planner through the learned surrogate, position / orientation error per speed."""
    summary = _stored("surrogate_mpc.json", figures)["chosen"]["summary"]
    return _table(["", *SPEED_HEADS, "average"],
                  [["surrogate MPC (deployable), mm / deg", *_pose(summary, 2)]])


def seed_tuning(figures=None, key: str = "choice") -> list:
    """alpha over training seeds: per candidate each arm's seed mean (the chosen in bold) and its seeds, mm (key:
    "choice", at N_p = 250 with each arm's N_p = 100 configuration beside it, or "shipped_choice", at N_p = 100)."""
    choice = _stored("seed_tuning.json", figures)[key]
    arms = ("augmented", "non_augmented")
    alphas = sorted({float(a) for arm in arms for a in choice[arm]["candidates"]})

    def cell(arm, alpha):
        found = [c for a, c in choice[arm]["candidates"].items() if float(a) == alpha]
        if not found:
            return "-"
        mean = f"{found[0]['mean']:.2f}"
        if float(choice[arm]["chosen"]) == alpha:
            mean = f"**{mean}**"
        return f"{mean} (" + ", ".join(f"{v:.2f}" for v in found[0]["per_seed"]) + ")"

    def plain(alpha):  # decimals, never an exponent: the values the docs and config.py write
        return f"{alpha:.10f}".rstrip("0")

    rows = [[plain(a), *(cell(arm, a) for arm in arms)] for a in alphas]
    if all("reference" in choice[arm] for arm in arms):  # each arm's N_p = 100 configuration, measured beside them
        refs = [choice[arm]["reference"] for arm in arms]
        rows.append([f"N_p = {refs[0]['horizon_steps']}, its alpha", *(
            f"{r['mean']:.2f} (" + ", ".join(f"{v:.2f}" for v in r["per_seed"]) + f") at {plain(r['alpha'])}"
            for r in refs)])
    return _table(["alpha", "augmented", "Dataset Ref"], rows)


def seed_tuning_beta(figures=None, key: str = "choice") -> list:
    """The position-only policy's beta over training seeds (at the augmented policy's chosen alpha): per candidate
    its seed mean (the chosen in bold) and its seeds, mm, and (key "choice") its N_p = 100 configuration beside
    them."""
    r = _stored("seed_tuning.json", figures)[key]["position_only"]

    def summary(c, bold=False):
        mean = f"**{c['mean']:.2f}**" if bold else f"{c['mean']:.2f}"
        return f"{mean} (" + ", ".join(f"{v:.2f}" for v in c["per_seed"]) + ")"

    rows = [[f"{float(b):g}", summary(c, float(b) == r["chosen"])]
            for b, c in sorted(r["candidates"].items(), key=lambda item: float(item[0]))]
    if "reference" in r:
        rows.append([f"N_p = {r['reference']['horizon_steps']}, {r['reference']['value']:g}", summary(r["reference"])])
    return _table(["beta", "position-only"], rows)


SURROGATE_LABELS = {"GRU surrogate (eq. 1)": "GRU surrogate (eq. 1)",
                    "memoryless MLP": "memoryless MLP, trained the same way",
                    "nominal kinematics": "nominal kinematics, commanded velocities",
                    "zero-order hold": "zero-order hold"}


def surrogate(figures=None) -> list:
    """The surrogate against its baselines: auto-regressive prediction error at 1, 50 and 250 steps, orientation at
    50, and over the long free run (the learned one's 50-step and free-run errors in bold)."""
    models = _stored("surrogate_horizon.json", figures)["summary"]["models"]
    rows = []
    for name, label in SURROGATE_LABELS.items():
        m = models[name]
        bold = "**" if name == "GRU surrogate (eq. 1)" else ""
        rows.append([label, f"{m['position_mm_1']:.2f} mm", f"{bold}{m['position_mm_50']:.2f} mm{bold}",
                     f"{m['position_mm_250']:.2f} mm", f"{m['orientation_deg_50']:.2f} deg",
                     f"{bold}{m['long_run_position_mm']:.1f} mm{bold}"])
    return _table(["model", "1 step", "50 steps (1 s)", "250 steps (5 s)", "orientation, 50 steps", "74 s free run"],
                  rows)


ABLATION_ROWS = {  # ablation row -> (label, what differs from the augmented policy)
    "augmented": ("augmented (the paper's method)", "-"),
    "augmented_seed1": ("its second training seed", "the seed"),
    "measured_ref": ("measured future poses, unperturbed", "no perturbations"),
    "commanded_augmented": ("commanded references, perturbed", "the base path"),
    "non_augmented": ("Dataset Ref (the paper's baseline)", "both"),
    "non_augmented_seed1": ("Dataset Ref, second seed", "both, and the seed"),
    "augmented_no_state": ("without h_t", "the surrogate state as input"),
    "augmented_memoryless": ("trained through the memoryless MLP (and deployed with it)", "the recurrent surrogate"),
    "augmented_relative": ("references relative to the pose", "the input encoding"),
    "non_augmented_relative": ("Dataset Ref, references relative to the pose", "both, and the encoding"),
}


def ablation(figures=None) -> list:
    """The ablation at the shipped seed: each row's position error per speed and on average, mm."""
    rows = _stored("ablation.json", figures)["rows"]
    out = [[label, differs, " / ".join(f"{rows[n]['summary'][k]['position_mm']:.2f}" for k in SPEEDS),
            f"{rows[n]['summary']['average']['position_mm']:.2f}"] for n, (label, differs) in ABLATION_ROWS.items()]
    return _table(["policy", "what differs from the augmented policy", "position (mm)", "average"], out)


def setpoint(figures=None) -> list:
    """The setpoint hold: each Jacobian mode's peak-to-peak excursion / rms speed of the tip over the hold's tail at
    each gain, at the mode's swept damping and rotation weight (figures/jacobian_sweep.json's best)."""
    from .jacobian_sweep import jacobian_config

    rows = _stored("setpoint_hold.json", figures)["rows"]
    best = _stored("jacobian_sweep.json", figures)["best"]
    gains = sorted({r["gain_per_s"] for r in rows if "gain_per_s" in r})
    out = []
    for mode, label in (("feedback", "Jacobian feedback-only"), ("hybrid", "Jacobian hybrid")):
        w = jacobian_config(best[mode]).rotation_weight_mm_per_rad
        by_gain = {r["gain_per_s"]: r for r in rows if r["mode"] == mode}
        cells = [f"{by_gain[g]['tail_peak_to_peak_mm']:.1f} / {by_gain[g]['tail_speed_rms_mm_s']:.1f}" for g in gains]
        if not out:  # the first cell carries the units
            first = by_gain[gains[0]]
            cells[0] = f"{first['tail_peak_to_peak_mm']:.1f} mm / {first['tail_speed_rms_mm_s']:.1f} mm/s"
        out.append([f"{label} (damping {best[mode]['damping']:g}, w_R = {w:g} mm/rad)", *cells])
    return _table(["controller", *(f"K = {g:g} /s" for g in gains)], out)


TUNING_RECORDS = ("action_weight", "dataset_ref_action_weight", "horizon", "motion_weight", "orientation_amplitude",
                  "position_scale", "mask_probability")  # figures/<stem>_tuning.json in the order the choices are
#   made (studies/tuning.py's shipped_choices, tested)


def tuning_lines(report: dict) -> list[str]:
    """One line per candidate of a stored tuning report (figures/*_tuning.json): its value, the step-weighted
    errors on the tuning figure eight (mm, deg) and the position error at each speed (mm)."""
    field = next(k[len("best_"):] for k in report if k.startswith("best_"))
    speeds = [str(v) for v in report["speeds_mm_s"]]
    return [f"{field} {row[field]:7g}: figure eight {row['average']['position_mm']:6.2f} mm, "
            f"{row['average']['orientation_deg']:5.2f} deg ({' / '.join(f'{float(v):g}' for v in speeds)} mm/s: "
            + " / ".join(f"{row[k]['position_mm']:.1f}" for k in speeds) + ")" for row in report["rows"]]


def claims(figures=None) -> list:
    """The paper's claims table, as `tdcr-lite claims` wrote it into figures/claims.md (its first table)."""
    path = artefacts.path(figures or artefacts.FIGURES) / "claims.md"
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise StoredFileError(f"{path}: cannot be read ({exc.strerror}); `tdcr-lite claims` writes it") from None
    start = next((k for k, line in enumerate(lines) if line.startswith("|")), None)
    if start is None:
        raise StoredFileError(f"{path}: holds no table; expected the claims table `tdcr-lite claims` writes")
    end = next((k for k in range(start, len(lines)) if not lines[k].startswith("|")), len(lines))
    return lines[start:end]


TABLES = {"claims": claims, "table1": table1, "table1-planners": lambda figures=None: table1(figures, planners=True),
          "seed-arms": seed_arms, "seed-ratios": seed_ratios, "diversity": diversity, "heldout": heldout,
          "start": start, "floor": floor, "surrogate-mpc": surrogate_mpc, "seed-tuning": seed_tuning,
          "seed-tuning-beta": seed_tuning_beta,
          "seed-tuning-shipped": lambda figures=None: seed_tuning(figures, "shipped_choice"),
          "seed-tuning-beta-shipped": lambda figures=None: seed_tuning_beta(figures, "shipped_choice"),
          "surrogate": surrogate, "ablation": ablation,
          "setpoint": setpoint}


def redraw(text: str, figures=None, where: str = "text") -> str:
    """text with every marked table replaced by its drawing from the stored files. An unknown name is refused."""
    lines, out, k = text.splitlines(), [], 0
    while k < len(lines):
        out.append(lines[k])
        match = MARKER.match(lines[k])
        k += 1
        if not match:
            continue
        name = match.group(1)
        if name not in TABLES:
            raise ValueError(f"{where} line {k}: unknown table {name!r}; expected one of {sorted(TABLES)}")
        while k < len(lines) and lines[k].startswith("|"):
            k += 1  # the old table
        try:
            out += TABLES[name](figures)
        except StoredFileError:  # names its file already
            raise
        except (KeyError, TypeError, IndexError, AttributeError, ValueError) as exc:
            raise StoredFileError(f"{where} line {k}: table {name!r}: a stored file it is drawn from is not of the "
                                  f"kind it expects ({type(exc).__name__}: {exc})") from None
    return "\n".join(out) + ("\n" if text.endswith("\n") else "")


def stale(docs=DOCS, figures=None) -> list:
    """The docs whose marked tables differ from their drawings."""
    return [doc for doc in docs if redraw(artefacts.path(doc).read_text(), figures, doc) != artefacts.path(doc).read_text()]


def update(docs=DOCS, figures=None) -> list:
    """Redraw every marked table of docs in place; the docs that changed."""
    from ..atomic import atomic_write

    changed = []
    for doc in docs:
        path: Path = artefacts.path(doc)
        text = path.read_text()
        new = redraw(text, figures, doc)
        if new != text:
            with atomic_write(path, "w") as f:
                f.write(new)
            changed.append(doc)
    return changed
