"""The paper's claims against the synthetic robot: one row per claim, each with a verdict by one written rule.

    rows = claims(figures)        # the stored files -> [row dict], every number read from figures/
    markdown(rows)                # figures/claims.md: the table README.md, docs/results.md and notebook 05 show
    stage(figures)                # writes figures/claims.json and figures/claims.md (`tdcr-lite claims`)

Each claim is a statement about one measured quantity q: "q lies below (or above) a threshold", with the paper's
value of q where the paper gives one. The verdict compares the 95 % interval of q with both (`verdict`):

    Yes           the interval lies on the claim's side of the threshold and reaches the paper's value
    Partly        the interval lies on the claim's side, but wholly short of the paper's value;
                  or, for a claim made at three speeds, it holds at some speeds and not at others
    No            the interval lies on the other side of the threshold
    Not resolved  the interval holds the threshold
    One seed      one training per point: the value is shown, and no verdict is given

A claim made per speed gets a verdict at each speed; the row's verdict combines them (`combined`). The interval
is the seed study's bootstrap interval over training seeds, or a Fisher interval over policies for a correlation.
The rule was written before these rows were computed from it; the thresholds are the paper's own claims (a ratio
below 1 for "lower", a correlation above STRONG_R for "strong").
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tdcr_lite.atomic import atomic_write, read_json, write_json
from tdcr_lite.paper import artefacts
from tdcr_lite.paper.table1 import PAPER_TABLE1

from . import seeds as seed_study
from . import statistics

SPEEDS = ("23.0", "38.0", "58.0")  # the stored files' speed keys, mm/s
KEYS = (*SPEEDS, "average")
YES, PARTLY, NO, NOT_RESOLVED, ONE_SEED = "Yes", "Partly", "No", "Not resolved", "One seed"
STRONG_R = 0.7  # a Pearson r above this reads as "strong", a common convention; the paper gives no number
FISHER_Z = 1.959964  # the normal quantile of a two-sided 95 % interval
RULE = (  # printed under the table
    f"- **{YES}**: the 95 % interval lies on the claim's side of its threshold and reaches the paper's value.",
    f"- **{PARTLY}**: the interval lies on the claim's side but wholly short of the paper's value, or the claim holds "
    "at some speeds only.",
    f"- **{NO}**: the interval lies on the other side of the threshold.",
    f"- **{NOT_RESOLVED}**: the interval holds the threshold.",
    f"- **{ONE_SEED}**: one training per point, so no interval and no verdict.",
)
VERDICT_ORDER = (YES, PARTLY, NO, NOT_RESOLVED, ONE_SEED)


# ------------------------------------------------------------------ the rule
def verdict(interval, threshold: float, side: str, paper: float | None = None) -> str:
    """The verdict of one interval [lo, hi] on a claim "q is `side` ('below' or 'above') threshold", with the
    paper's value of q (None where the paper gives none)."""
    lo, hi = interval
    below = side == "below"
    if not (lo <= hi) or side not in ("below", "above"):
        raise ValueError(f"verdict: expected an interval lo <= hi and side 'below' or 'above', got {interval}, {side!r}")
    if (lo > threshold) if below else (hi < threshold):
        return NO
    if (hi >= threshold) if below else (lo <= threshold):
        return NOT_RESOLVED
    if paper is None:
        return YES
    short = lo > paper if below else hi < paper  # every value in the interval weaker than the paper's
    return PARTLY if short else YES


def combined(verdicts) -> str:
    """One row's verdict from its per-speed verdicts: their common verdict, else Partly where the claim holds at
    some speed (Yes or Partly), else Not resolved."""
    verdicts = list(verdicts)
    if len(set(verdicts)) == 1:
        return verdicts[0]
    return PARTLY if {YES, PARTLY} & set(verdicts) else NOT_RESOLVED


# ------------------------------------------------------------------ the statistics a row needs
def fisher_interval(r: float, n: int) -> list:
    """The 95 % interval of a Pearson r over n pairs (Fisher's z: atanh(r) +- z / sqrt(n - 3))."""
    if n < 4:
        raise ValueError(f"fisher_interval: needs at least 4 pairs, got {n}")
    z, half = math.atanh(r), FISHER_Z / math.sqrt(n - 3)
    return [math.tanh(z - half), math.tanh(z + half)]


def speed_ratio(per_seed: dict, name: str) -> dict:
    """An arm's error at 58 mm/s over its error at 23 mm/s (ratio of seed means) with a bootstrap interval over
    its seeds; per_seed: {speed key: [error of each seed]}."""
    fast, slow = (np.asarray(per_seed[k], dtype=float) for k in (SPEEDS[-1], SPEEDS[0]))
    draws = statistics.resamples(seed_study.bootstrap_rng(name), len(fast))
    return {"point": float(fast.mean() / slow.mean()),
            "interval": statistics.percentile_interval(fast[draws].mean(1) / slow[draws].mean(1))}


def orientation_ratio(letters: dict, numerator: str, denominator: str) -> dict:
    """The ratio of two arms' seed-mean orientation errors on the letters ({arm: {seed: [run dict]}}, the seed
    study's stored runs), per speed and on average, by the seed study's own paired bootstrap
    (`seeds.ratio_statistics`): no new training."""
    name = f"orientation {numerator} over {denominator}"
    return seed_study.ratio_statistics(letters[numerator], letters[denominator], seed_study.bootstrap_rng(name),
                                       field="orientation_deg")


def over_fixed(stat: dict, value: float) -> dict:
    """A seed mean {mean, interval} divided by a fixed number (a deterministic controller's error)."""
    return {"point": stat["mean"] / value, "interval": [v / value for v in stat["interval"]]}


# ------------------------------------------------------------------ the rows
def _paper_ratio(a: str, b: str, field: int = 0) -> dict:
    """The paper's Table I ratio of row a over row b per speed and on average (field 0: position, 1: orientation)."""
    return {k: PAPER_TABLE1[a][i][field] / PAPER_TABLE1[b][i][field] for i, k in enumerate(KEYS)}


def _measured(stats: dict, side: str, paper: dict | None, threshold: float = 1.0, seeds: str = "") -> dict:
    """One configuration's measurement of a claim: its statistics per key, per-speed verdicts and the combination."""
    keys = [k for k in SPEEDS if k in stats] or ["value"]
    per = {k: verdict(stats[k]["interval"], threshold, side, None if paper is None else paper.get(k)) for k in keys}
    return {"statistics": stats, "verdicts": per, "verdict": combined(per.values()), "seeds": seeds}


def _per_seed(arm: dict) -> dict:
    return {k: v["per_seed"] for k, v in arm["position_mm"].items()}


def _seeds_of(arms: dict, *names) -> str:
    """'10 and 5': each arm's number of training seeds, 'N each' where they agree."""
    counts = [len(arms[n]["seeds"]) for n in names]
    return f"{counts[0]} each" if len(counts) > 1 and len(set(counts)) == 1 else " and ".join(map(str, counts))


def _one_seed(value: str) -> dict:
    return {"statistics": None, "verdicts": {}, "verdict": ONE_SEED, "seeds": "1 per point", "value": value}


def _row(claim: str, paper: str, paper_np: dict | None, shipped: dict | None, where: tuple) -> dict:
    """where: (command, file, time): what regenerates the row."""
    return {"claim": claim, "paper": paper, "paper_np": paper_np, "shipped": shipped,
            "command": where[0], "file": where[1], "time": where[2]}


SEEDS_CMD = ("tdcr-lite seeds --reuse", "seeds.json", "2.5 min from the stored runs")
SWEEPS_CMD = ("tdcr-lite reproduce", "sweeps.json", "5.6 min")


def claims(figures=None) -> list[dict]:
    """Every claim's row from the stored files of `figures` (default the repository's figures/): seeds.json,
    table1.json and sweeps.json."""
    figures = Path(figures or artefacts.path(artefacts.FIGURES))
    report, table, sweeps = (read_json(figures / n) for n in ("seeds.json", "table1.json", "sweeps.json"))
    stats = report["statistics"]["letters"]
    ratios, arms = stats["ratios"], stats["arms"]
    letters = seed_study.by_test_set(report["policies"])["letters"]
    rows = []

    paper = _paper_ratio("augmented", "non_augmented")
    rows.append(_row("Augmentation lowers the position error (augmented / Dataset Ref)", _ratios_text(paper), _measured(
        ratios["augmented_over_dataset_ref_np250"], "below", paper,
        seeds=_seeds_of(arms, "augmented_np250", "non_augmented_np250")), _measured(
        ratios["augmented_over_dataset_ref"], "below", paper, seeds=_seeds_of(arms, "augmented", "non_augmented")),
        SEEDS_CMD))

    paper = _paper_ratio("augmented", "non_augmented", field=1)
    rows.append(_row("Augmentation lowers the orientation error (augmented / Dataset Ref)", _ratios_text(paper),
                     _measured(orientation_ratio(letters, "augmented_np250", "non_augmented_np250"), "below", paper,
                               seeds=_seeds_of(arms, "augmented_np250", "non_augmented_np250")),
                     _measured(orientation_ratio(letters, "augmented", "non_augmented"), "below", paper,
                               seeds=_seeds_of(arms, "augmented", "non_augmented")), SEEDS_CMD))

    best = best_jacobian(table)
    paper = _paper_ratio("augmented", "jacobian_hybrid")
    rows.append(_row("The policy beats the Jacobian controller in position (augmented / best Jacobian variant)",
                     _ratios_text(paper) + " (the hybrid)",
                     *(_measured({k: over_fixed(arms[arm]["position_mm"][k], best[k]) for k in KEYS}, "below", paper,
                                 seeds=_seeds_of(arms, arm) + " (the Jacobian is deterministic)")
                       for arm in ("augmented_np250", "augmented")),
                     ("tdcr-lite seeds --reuse", "seeds.json, table1.json", "2.5 min from the stored runs")))

    paper = {"value": PAPER_TABLE1["augmented"][2][0] / PAPER_TABLE1["augmented"][0][0]}
    rows.append(_row("The error grows with speed (augmented, 58 / 23 mm/s)", f"{paper['value']:.2f}",
                     *(_measured({"value": speed_ratio(_per_seed(arms[arm]), f"speed {arm}")}, "above",
                                 paper, seeds=_seeds_of(arms, arm)) for arm in ("augmented_np250", "augmented")),
                     SEEDS_CMD))

    paper = _paper_ratio("position_only", "augmented")
    rows.append(_row("A position-only policy is more precise in position (position-only / augmented)",
                     _ratios_text(paper), None, _measured(ratios["position_only_over_augmented"], "below", paper,
                                                          seeds=_seeds_of(arms, "position_only", "augmented")),
                     SEEDS_CMD))

    n_p = sweeps["n_p_curve_mm"]
    rows.append(_row("N_p = 50 fails (Fig. 5)", f"{sweeps['paper_fig5_mm']['50']:.2f} mm at N_p = 50", None, _one_seed(
        f"{n_p['50']:.1f} mm at N_p = 50, {sweeps['np50_over_worst_np_ge150']:.1f} x the worst N_p >= 150"),
        SWEEPS_CMD))

    r = ratios["augmented_np250_over_np100"]
    rows.append(_row("A longer N_p helps (augmented, N_p = 250 / 100)", "slight gains beyond N_p = 150 (Fig. 5)",
                     _measured(r, "below", None, seeds=_seeds_of(arms, "augmented_np250", "augmented")), None,
                     SEEDS_CMD))

    n_r = sweeps["n_r_curve_mm"]
    rows.append(_row("The error falls as N_r grows, flattening beyond 50 (Fig. 4)", "falls, then flattens", None,
                     _one_seed(" / ".join(f"{n_r[k]:.1f}" for k in sorted(n_r, key=float)) + " mm at N_r = "
                               + " / ".join(sorted(n_r, key=float))), SWEEPS_CMD))

    fig3 = sweeps["fig3"]
    n = fig3["n_policies"] - fig3["n_diverged"]
    stat = {"value": {"point": fig3["pearson_r_tracking"], "interval": fisher_interval(fig3["pearson_r_tracking"], n)}}
    rows.append(_row("The surrogate's errors correlate strongly with the robot's (Fig. 3, Pearson r)",
                     "strong linear relation, y = 0.45 x", None,
                     _measured(stat, "above", None, threshold=STRONG_R, seeds=f"{n} policies, 1 seed each"),
                     SWEEPS_CMD))

    rows.append(_row("Perturbing the measured poses beats perturbing the commanded references (commanded / measured)",
                     "stated (section III), no number", *(_measured(ratios[name], "above", None, seeds=_seeds_of(
                         arms, *report["comparisons"][name])) for name in ("commanded_augmented_over_augmented_np250",
                                                                           "commanded_augmented_over_augmented")),
                     SEEDS_CMD))
    return rows


def best_jacobian(table: dict) -> dict:
    """The best Jacobian variant's position error per speed (the checks' choice) and its best average, mm."""
    rows = table["rows"]
    out = {k: rows[table["checks"][k]["best_jacobian"]][k]["position_mm"] for k in SPEEDS}
    out["average"] = min(r["average"]["position_mm"] for name, r in rows.items() if name.startswith("jacobian"))
    return out


# ------------------------------------------------------------------ the table
def _ratios_text(paper: dict) -> str:
    return " / ".join(f"{paper[k]:.2f}" for k in SPEEDS) + f" (average {paper['average']:.2f})"


def _interval_text(stat: dict) -> str:
    return f"{stat['point']:.2f} [{stat['interval'][0]:.2f}, {stat['interval'][1]:.2f}]"


def _cell(measured: dict | None) -> str:
    if measured is None:
        return "not measured"
    if measured["statistics"] is None:
        return measured["value"]
    s = measured["statistics"]
    return _interval_text(s["average"] if "average" in s else s["value"])


def verdict_cell(row: dict) -> str:
    parts = [(name, row[key]["verdict"]) for key, name in (("paper_np", "N_p = 250"), ("shipped", "N_p = 100"))
             if row[key] is not None]
    if row["paper_np"] is not None and row["shipped"] is not None:
        return f"**{parts[0][1]}** (N_p = 100: {parts[1][1]})"
    if row["paper_np"] is None and row["shipped"]["verdict"] != ONE_SEED and row["file"] == "seeds.json":
        return f"**{parts[0][1]}** (at N_p = 100 only)"  # not the paper's configuration: say so beside the word
    return f"**{parts[0][1]}**"


def markdown_table(rows: list[dict]) -> list[str]:
    """The claims table's lines: one row per claim."""
    lines = ["| claim | the paper (N_p = 250) | here, N_p = 250 | here, shipped N_p = 100 | seeds | verdict | "
             "regenerated by |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        shown = [m["seeds"] for m in (r["paper_np"], r["shipped"]) if m is not None]
        seeds = shown[0] if len(set(shown)) == 1 else f"{shown[0]} (N_p = 100: {shown[1]})"
        lines.append(f"| {r['claim']} | {r['paper']} | {_cell(r['paper_np'])} | {_cell(r['shipped'])} | {seeds} | "
                     f"{verdict_cell(r)} | `{r['command']}` ({r['file']}, {r['time']}) |")
    return lines


def _detail(rows: list[dict]) -> list[str]:
    """Per speed, each measured row's statistic and verdict."""
    lines = ["| claim | configuration | 23 mm/s | 38 mm/s | 58 mm/s |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        for key, name in (("paper_np", "N_p = 250"), ("shipped", "N_p = 100")):
            m = r[key]
            if m is None or m["statistics"] is None or not set(SPEEDS) <= set(m["statistics"]):
                continue
            lines.append(f"| {r['claim']} | {name} | " + " | ".join(
                f"{_interval_text(m['statistics'][k])} {m['verdicts'][k]}" for k in SPEEDS) + " |")
    return lines


def markdown(rows: list[dict]) -> str:
    """figures/claims.md: the table, the rule under it, then each per-speed verdict."""
    lines = ["# The paper's claims on the synthetic robot", "", *markdown_table(rows), "",
             "Each verdict follows one rule, applied by `studies/claims.py` to the 95 % interval.", "", *RULE, "",
             "## Per speed", "", "Ratio of seed means [95 % interval] and its verdict at each speed:", "",
             *_detail(rows)]
    return "\n".join(lines) + "\n"


def stage(figures=None) -> list[dict]:
    """Write figures/claims.json (every row with its statistics and verdicts) and figures/claims.md."""
    figures = Path(figures or artefacts.path(artefacts.FIGURES))
    rows = claims(figures)
    write_json(figures / "claims.json", {"rule": list(RULE), "strong_r": STRONG_R, "rows": rows,
                                         "command": "tdcr-lite claims"})
    text = markdown(rows)
    path = figures / "claims.md"
    if not path.is_file() or path.read_text() != text:
        with atomic_write(path, "w") as f:
            f.write(text)
    return rows
