"""Every number README, docs/ and the notebooks' text state is traced to what holds it: each quote is formatted from
its stored file (figures/) and key, a robot constant or the configuration, and a number in the text that is none of
them (nor a listed paper value, criterion, or a printout that no file stores) fails."""
import json
import re
from pathlib import Path

from tdcr_lite.paper import config, doc_tables, table1

from studies import claims, seed_tuning

ROOT = Path(__file__).resolve().parents[1]


def seed_quotes() -> dict:
    """The seed study's numbers the README and docs/results.md quote, formatted from figures/seeds.json:
    {what: text}."""
    stats = json.loads((ROOT / "figures" / "seeds.json").read_text())["statistics"]

    def ratio(test_set, name, key="average"):
        r = stats[test_set]["ratios"][name][key]
        return f"{r['point']:.2f} [{r['interval'][0]:.2f}, {r['interval'][1]:.2f}]"

    def mean(test_set, arm):
        a = stats[test_set]["arms"][arm]["position_mm"]["average"]
        return f"{a['mean']:.2f}{{}} [{a['interval'][0]:.2f}, {a['interval'][1]:.2f}]"  # with " mm" or without

    return {"headline ratio": ratio("letters", "augmented_over_dataset_ref"),
            "headline ratio, second robot": ratio("letters_robot2", "augmented_over_dataset_ref"),
            "headline ratio, family": ratio("family", "augmented_over_dataset_ref"),
            "N_p = 250 ratio": ratio("letters", "augmented_over_dataset_ref_np250"),
            "position-only ratio": ratio("letters", "position_only_over_augmented"),
            "augmented mean": mean("letters", "augmented"), "Dataset Ref mean": mean("letters", "non_augmented"),
            "memoryless ratio": ratio("letters", "augmented_memoryless_over_augmented"),
            "no h_t ratio": ratio("letters", "augmented_no_state_over_augmented"),
            "commanded references ratio": ratio("letters", "commanded_augmented_over_augmented")}


def diversity_quotes() -> dict:
    """The data-diversity study's ratios the README and docs quote, formatted from figures/diversity.json."""
    stats = json.loads((ROOT / "figures" / "diversity.json").read_text())["statistics"]

    def ratio(test_set, name):
        r = stats[test_set]["ratios"][name]["average"]
        return f"{r['point']:.2f} [{r['interval'][0]:.2f}, {r['interval'][1]:.2f}]"

    return {"a third of the sessions, letters": ratio("letters", "third_of_sessions"),
            "a third of the sessions, family": ratio("family", "third_of_sessions"),
            "circles only, family": ratio("family", "circles")}


# ------------------------------------------------------------------ every number of README's results, traced
NUMBER = re.compile(r"(?<![\w.])\d+\.\d{2,}(?![\d])")  # a measured number: two or more decimals


def stored(name: str, keys: str):
    """figures/<name>'s value at a key path of '/'-separated keys (list items by index)."""
    value = json.loads((ROOT / "figures" / name).read_text())
    for part in filter(None, keys.split("/")):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def kernel_spread(arm: str, kind: str = "run_max_relative") -> float:
    """The largest relative move of one kind of number of an arm on another kernel path
    (figures/seed_kernel_spread.json, `benchmarks/seed_kernel_spread.py`)."""
    return stored("seed_kernel_spread.json", f"arms/{arm}/{kind}")


def percent(x: float, digits: int) -> str:
    return f"{100 * x:.{digits}f} %"


def sci(x: float) -> str:
    """x as 9.2e-5 (one decimal, the exponent without its leading zero)."""
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _interval(stat: dict, unit: str = "") -> str:
    """'mean unit [lo, hi]' as the docs quote a statistic of figures/seeds.json or diversity.json."""
    point = stat["mean"] if "mean" in stat else stat["point"]
    return f"{point:.2f}{unit} [{stat['interval'][0]:.2f}, {stat['interval'][1]:.2f}]"


SPEED_KEYS = ("23.0", "38.0", "58.0")


def seed_mean(arm, test_set="letters"):
    return _interval(stored("seeds.json", f"statistics/{test_set}/arms/{arm}/position_mm/average"), " mm")


def seed_ratio(name, test_set="letters", key="average"):
    return _interval(stored("seeds.json", f"statistics/{test_set}/ratios/{name}/{key}"))


def seed_points(name, test_set="letters"):
    """A ratio's points at the three speeds, 'a / b / c'."""
    return " / ".join(f"{stored('seeds.json', f'statistics/{test_set}/ratios/{name}/{s}')['point']:.2f}"
                      for s in SPEED_KEYS)


def per_speed(name, keys):
    """'a / b / c' of figures/<name> at keys.format(speed) for the three speeds."""
    return " / ".join(f"{stored(name, keys.format(s)):.2f}" for s in SPEED_KEYS)


def margin(arm):
    """How far the chosen alpha's seed mean lies below the next best candidate's, mm (figures/seed_tuning.json)."""
    means = sorted(c["mean"] for c in stored("seed_tuning.json", f"choice/{arm}/candidates").values())
    return f"{means[1] - means[0]:.2f}"


def diversity_ratio(test_set, name):
    return _interval(stored("diversity.json", f"statistics/{test_set}/ratios/{name}/average"))


NO_STATE_NP250 = "augmented_no_state_over_augmented_np250"  # the ablation's verdicts at N_p = 250
NOT_RESOLVED_AT_NP250 = (NO_STATE_NP250, "commanded_augmented_over_augmented_np250")
RESOLVED_AT_NP250 = ("augmented_memoryless_over_augmented_np250", "augmented_relative_over_augmented_np250",
                     "non_augmented_relative_over_dataset_ref_np250")


def stored_quotes() -> dict:
    """{what: text} of measured numbers the docs quote (docs/findings.md picks from them), formatted from the
    stored file and key that holds it."""
    return {
        "augmented mean": seed_mean("augmented"), "Dataset Ref mean": seed_mean("non_augmented"),
        "headline ratio": seed_ratio("augmented_over_dataset_ref"),
        "headline ratio, second robot": seed_ratio("augmented_over_dataset_ref", "letters_robot2"),
        "headline ratio, family": seed_ratio("augmented_over_dataset_ref", "family"),
        "held difference, letters": f"{stored('seed_breakdown.json', 'sets/letters/groups/all/difference/held_mm'):.2f} mm",
        "held difference, family": f"{stored('seed_breakdown.json', 'sets/family/groups/all/difference/held_mm'):.2f} mm",
        "N_p = 250 augmented": seed_mean("augmented_np250"), "N_p = 250 Dataset Ref": seed_mean("non_augmented_np250"),
        "N_p = 250 ratio": seed_ratio("augmented_over_dataset_ref_np250"),
        "N_p = 250 ratio, second robot": f"second robot {seed_ratio('augmented_over_dataset_ref_np250', 'letters_robot2')}",
        "N_p = 250 ratio, family": f"family {seed_ratio('augmented_over_dataset_ref_np250', 'family')}",
        "N_p = 250 ratio, N_p = 100 alphas": f"N_p = 100, {seed_ratio('augmented_over_dataset_ref_np250_np100_alpha')}",
        "a third of the sessions, letters": diversity_ratio("letters", "third_of_sessions"),
        "a third of the sessions, family": diversity_ratio("family", "third_of_sessions"),
        "circles only, family": diversity_ratio("family", "circles"),
        "memoryless ratio": seed_ratio("augmented_memoryless_over_augmented"),
        "no h_t ratio": seed_ratio("augmented_no_state_over_augmented"),
        "commanded references ratio": seed_ratio("commanded_augmented_over_augmented"),
        "measured poses, N_p = 100": seed_mean("measured_ref"),
        "measured poses, N_p = 250": seed_mean("measured_ref_np250"),
        "every interval below 0.6": below(0.6, [stored("seeds.json", f"statistics/letters/ratios/augmented_over_dataset_ref/{s}")
                                                ["interval"][1] for s in SPEED_KEYS], "every speed's interval below 0.6"),
    }


def _ordinal(n: int) -> str:
    return f"{n}{'st' if n == 1 else 'nd' if n == 2 else 'rd' if n == 3 else 'th'}"


def seed0_rank(arm: str) -> str:
    """Where seed 0's average lies among an arm's seeds on Table I's pairs (1st: the lowest error)."""
    a = stored("seeds.json", f"statistics/letters/arms/{arm}")
    values = a["position_mm"]["average"]["per_seed"]
    return f"{_ordinal(sorted(values).index(values[a['seeds'].index(0)]) + 1)} of {len(values)}"


def claim_verdicts(start: str, key: str = "paper_np") -> dict:
    """The per-speed verdicts of the claims row whose claim starts with `start` (figures/claims.json)."""
    row = next(r for r in stored("claims.json", "rows") if r["claim"].startswith(start))
    return row[key]["verdicts"]


README_TIMES = {"2.5"}  # the commands table's measured durations (min): timed runs, not stored results


def readme_results_quotes() -> dict:
    """{what: text} of every number and verdict README's Results prose states (its two tables are drawn)."""
    arms = stored("seeds.json", "statistics/letters/arms")
    upper = {s: stored("seeds.json", f"statistics/letters/ratios/augmented_over_dataset_ref_np250/{s}/interval")[1]
             for s in SPEED_KEYS}
    jac = [claim_verdicts("The policy beats the Jacobian", k) for k in ("paper_np", "shipped")]
    return {
        "N_p = 250 at the lower speeds": holds(upper["23.0"] < 1 and upper["38.0"] < 1,
                                               "augmentation lowers the position error at 23 and 38 mm/s"),
        "N_p = 250 at 58 mm/s": holds(upper["58.0"] >= 1, "At 58 mm/s the interval\n  reaches 1"),
        "failed holds": "Dataset Ref fails {} of {} holds, the\n  augmented policy {} of {}".format(
            arms["non_augmented"]["failed_holds"], arms["non_augmented"]["runs"], arms["augmented"]["failed_holds"],
            arms["augmented"]["runs"]),
        "the family at N_p = 250": holds(spans_one(stored("seeds.json", "statistics/family/ratios/"
                                                          "augmented_over_dataset_ref_np250/average/interval")),
                                         "the two are not resolved: "
                                         + seed_ratio("augmented_over_dataset_ref_np250", "family")),
        "the Jacobian": holds(all([v[s] for s in SPEED_KEYS[:2]] == ["No", "No"] and v["58.0"] in ("Yes", "Partly")
                                  for v in jac), "The best Jacobian variant beats the policy at 23 and 38 mm/s. The "
                                                 "policy beats it at 58 mm/s."),
        "Fig. 3": holds(claim_verdicts("The surrogate's errors", "shipped")["value"] == "Not resolved",
                        f"r is not resolved from {claims.STRONG_R:g}"),
        "seed 0's rank": f"seed 0, which ranks {seed0_rank('augmented')} for the augmented policy and "
                         f"{seed0_rank('non_augmented')} for Dataset Ref",
    }


ANY_NUMBER = re.compile(r"(?<![\w.])\d+\.\d+(?![\de])")  # one decimal or more (not a mantissa: 1.9e-6)


def unquoted(text: str, quotes, allowed=(), pattern=NUMBER) -> list:
    """The measured numbers of text (by default two or more decimals) that are in none of the quotes nor allowed."""
    known = {n for quote in quotes for n in pattern.findall(quote)} | set(allowed)
    return [n for n in pattern.findall(text) if n not in known]


def below(bound: float, values, text: str) -> str:
    """text when every value is below bound, else a text no doc says: a claim quoted only while it holds."""
    return text if max(values) < bound else f"(not true: {max(values):.2f} >= {bound}) {text}"


def holds(condition: bool, text: str) -> str:
    """text while condition holds, else a text no doc says: a verdict quoted only while the numbers bear it out."""
    return text if condition else f"(no longer true) {text}"


def spans_one(interval) -> bool:
    """An interval of a ratio that does not resolve it from 1."""
    return interval[0] <= 1.0 <= interval[1]


def prose(doc: str, section: str | None = None) -> str:
    """A doc's text (of one '## ' section, if given) without its drawn tables, line breaks as spaces."""
    text = (ROOT / doc).read_text()
    if section:
        start = text.index(f"## {section}")
        end = text.find("\n## ", start + 1)
        text = text[start:end if end > 0 else len(text)]
    lines, keep, drawn = text.splitlines(), [], False
    for line in lines:
        if doc_tables.MARKER.match(line):
            drawn = True
            continue
        drawn = drawn and line.startswith("|")
        if not drawn:
            keep.append(line)
    return " ".join(" ".join(keep).split())


PAPER_NUMBERS = ({f"{v:.2f}" for rows in table1.PAPER_TABLE1.values() for pair in rows for v in pair if v is not None}
                 | {"0.49", "0.46", "0.53", "0.45", "124.94"})  # the paper's Table I, ratios, Fig. 3 slope, Fig. 5


def test_every_number_of_readmes_results_is_a_stored_one():
    """Each number README's results quote is its stored file's value at its key, and no measured number there is
    without one: a number that went stale, or one added without a source, fails. The paper's own numbers are
    PAPER_NUMBERS (not measurements)."""
    text, quotes = prose("README.md", "Results"), readme_results_quotes()
    missing = {what: quote for what, quote in quotes.items() if " ".join(quote.split()) not in text}
    assert not missing, f"README.md: quote these as figures/ has them: {missing}"
    loose = unquoted(text, quotes.values(), PAPER_NUMBERS | README_TIMES | {f"{claims.STRONG_R:g}"}, ANY_NUMBER)
    assert not loose, f"README.md results: numbers with no stored source in readme_results_quotes(): {loose}"


def test_a_number_without_a_source_is_caught():
    assert unquoted("the error is 12.34 mm [1.00, 2.00]", ["12.34 mm"]) == ["1.00", "2.00"]
    assert unquoted("Python 3.11, 0.49 / 0.46", [], {"0.49", "0.46"}) == ["3.11"]


def results_quotes() -> dict:
    """{what: text} of every measured number docs/results.md's prose quotes, formatted from its stored file and key
    (its tables of measured numbers are drawn)."""
    def row(name, speed="average", field="position_mm"):
        return stored("table1.json", f"rows/{name}/{speed}/{field}")

    def check(field):
        return per_speed("table1.json", "checks/{}/" + field)

    def avg_check(field):
        return f"{stored('table1.json', f'checks/average/{field}'):.2f}"

    def ratio(name, speed):
        return stored("seeds.json", f"statistics/letters/ratios/{name}/{speed}")

    def oracle_tuning(name):
        return f"{stored('oracle_tuning.json', f'rows/{name}/summary/average/position_mm'):.2f}"

    def oracle_run(name):
        return f"{stored('oracle.json', f'runs/{name}/summary/average/position_mm'):.2f} mm"

    def heldout_ratio(test_set, name):
        return f"{stored('heldout.json', f'ratios/{test_set}/average/{name}'):.2f}"

    mask = {r["mask_probability"]: r["average"]["position_mm"] for r in stored("mask_probability_tuning.json", "rows")}
    mpc = " / ".join(f"{stored('surrogate_mpc.json', f'tuning/rows/{n}/summary/average/position_mm'):.2f}"
                     for n in ("sigma3_beta0.0001", "sigma3_beta0.001", "sigma6_beta0.0001", "sigma6_beta0.001"))
    shipped_family = stored("diversity.json", "statistics/family/ratios/shipped/average")
    best = [row(stored("table1.json", f"checks/{s}/best_jacobian"), s) for s in SPEED_KEYS]
    start_from_data = max(p["start_from_data_mm"] for p in stored("seed_breakdown.json", "sets/letters/paths").values())
    seeds_mean = stored("seeds.json", "statistics/letters/arms/augmented/position_mm/average/mean")
    hold = {(r["mode"], r["gain_per_s"]) if "gain_per_s" in r else r["mode"]: r for r in stored("setpoint_hold.json", "rows")}
    mpc_runs = [r["position_mm"] for r in stored("surrogate_mpc.json", "chosen/runs")]
    mpc_b = {r["speed_mm_s"]: r["position_mm"] for r in stored("surrogate_mpc.json", "chosen/runs") if r["trajectory"] == "B"}

    def curve(name):
        values = stored("sweeps.json", name)
        return " / ".join(f"{values[k]:.1f}" for k in sorted(values, key=float)) + " mm"
    third_family = stored("diversity.json", "statistics/family/ratios/third_of_sessions/average")

    def claim_row(prefix):  # a row of figures/claims.json by the start of its claim
        return next(r for r in stored("claims.json", "rows") if r["claim"].startswith(prefix))

    def spans(interval, value):
        return interval[0] <= value <= interval[1]

    paper_ratios = [a / d for (a, _), (d, _) in zip(table1.PAPER_TABLE1["augmented"][:3],
                                                    table1.PAPER_TABLE1["non_augmented"][:3])]
    jacobian_seeds = claim_row("The policy beats the Jacobian")["shipped"]["statistics"]
    speed_claim = claim_row("The error grows with speed")
    failed = stored("seeds.json", "statistics/letters/arms")
    return {
        "alphas": f"{config.SHIPPED_HORIZON.augmented_action_weight:g} perturbed, {config.SHIPPED_HORIZON.unperturbed_action_weight:g} unperturbed",
        "augmented / Dataset ref at the shipped seed": check("position_ratio_to_non_augmented"),
        "its average": f"against {avg_check('position_ratio_to_non_augmented')} here",
        "orientation ratios": f"orientation {check('orientation_ratio_to_non_augmented')}",
        "over ten seeds": f"{seed_points('augmented_over_dataset_ref')}, {seed_ratio('augmented_over_dataset_ref')}",
        "augmented / best Jacobian": check("position_ratio_to_best_jacobian"),
        "best at 23 mm/s": f"({row('jacobian_feedback_position', '23.0'):.2f} mm)",
        "the hybrid's one setting": " / ".join(f"{row('jacobian_hybrid', s):.2f}" for s in SPEED_KEYS) + " mm",
        "the settings per speed": " / ".join(f"{row('jacobian_per_speed', s):.2f}" for s in SPEED_KEYS) + " mm",
        "position-only against 6-DOF": f"{row('position_only'):.2f} against {row('augmented'):.2f} mm",
        "family, seed means": "({point:.2f}, its interval reaching {interval[1]:.2f})".format(
            **stored("seeds.json", "statistics/family/ratios/augmented_over_dataset_ref/average")),
        "breakdown, all runs": f"{stored('seed_breakdown.json', 'sets/letters/groups/all/difference/all_mm'):.2f} mm worse "
                               f"on the letters and {stored('seed_breakdown.json', 'sets/family/groups/all/difference/all_mm'):.2f} mm",
        "breakdown, held runs": f"{stored('seed_breakdown.json', 'sets/letters/groups/all/difference/held_mm'):.2f} and "
                                f"{stored('seed_breakdown.json', 'sets/family/groups/all/difference/held_mm'):.2f} mm",
        "N_p = 250 per speed": seed_points("augmented_over_dataset_ref_np250"),
        "N_p = 250 average": f"the average, {seed_ratio('augmented_over_dataset_ref_np250')}",
        "N_p = 250 elsewhere": f"On the second robot it is {seed_ratio('augmented_over_dataset_ref_np250', 'letters_robot2')} "
                               f"and on the held-out family {seed_ratio('augmented_over_dataset_ref_np250', 'family')}",
        "N_p = 250 on the family": f"({seed_mean('augmented_np250', 'family')} and {seed_mean('non_augmented_np250', 'family')})",
        "N_p = 250 at the N_p = 100 alphas": f"the ratio is {seed_ratio('augmented_over_dataset_ref_np250_np100_alpha')}",
        "measured poses at N_p = 250": f"({seed_ratio('augmented_over_measured_ref_np250')})",
        "N_p = 250 over 100": seed_ratio("augmented_np250_over_np100"),
        "position-only": seed_ratio("position_only_over_augmented"),
        "seed 0 against the mean": f"({row('augmented'):.2f} mm against the mean "
                                   f"{stored('seeds.json', 'statistics/letters/arms/augmented/position_mm/average/mean'):.2f})",
        "second robot": f"{stored('seeds.json', 'statistics/letters_robot2/arms/augmented/position_mm/average/mean'):.2f} mm on the second one",
        "ablation points": "memoryless surrogate ({:.2f} x the augmented policy's error), relative references ({:.2f} x) "
                           "and no h_t ({:.2f} x)".format(*(stored("seeds.json", f"statistics/letters/ratios/{n}/average")["point"]
                                                            for n in ("augmented_memoryless_over_augmented",
                                                                      "augmented_relative_over_augmented",
                                                                      "augmented_no_state_over_augmented"))),
        "commanded references": seed_ratio("commanded_augmented_over_augmented"),
        "the ablation at N_p = 250": "no h_t ({}) and the commanded references perturbed ({})".format(
            *(seed_ratio(n) for n in NOT_RESOLVED_AT_NP250)),
        "relative at N_p = 250": "the memoryless surrogate ({}), relative references for the augmented policy ({}) and "
                                 "for Dataset ref ({})".format(*(seed_ratio(n) for n in RESOLVED_AT_NP250)),
        "not resolved at N_p = 250": holds(all(spans_one(stored("seeds.json", f"statistics/letters/ratios/{n}/average/interval"))
                                               for n in NOT_RESOLVED_AT_NP250), "are not resolved from the augmented policy"),
        "relative still costs": holds(all(stored("seeds.json", f"statistics/letters/ratios/{n}/average/interval")[0] > 1
                                          for n in RESOLVED_AT_NP250), "still cost"),
        "third, letters": diversity_ratio("letters", "third_of_sessions"),
        "shipped, letters": diversity_ratio("letters", "shipped"),
        "third, family": diversity_ratio("family", "third_of_sessions"),
        "shipped, family": diversity_ratio("family", "shipped"),
        "overlap": f"{shipped_family['interval'][0]:.2f}-{third_family['interval'][1]:.2f}",
        "circles, letters": diversity_ratio("letters", "circles"),
        "circles, family": diversity_ratio("family", "circles"),
        "points": f"from {shipped_family['point']:.2f} to {third_family['point']:.2f}",
        "held-out at the seed": f"({heldout_ratio('family', 'augmented_over_dataset_ref')} against "
                                f"{heldout_ratio('letters', 'augmented_over_dataset_ref')})",
        "held-out over seeds": f"augmented {seed_mean('augmented', 'family')}, Dataset ref "
                               f"{seed_mean('non_augmented', 'family')}, ratio {seed_ratio('augmented_over_dataset_ref', 'family')} "
                               f"against {seed_ratio('augmented_over_dataset_ref')}",
        "mask": f"0.75 gave {mask[0.75]:.2f} mm",
        "Fig. 5's ratio": f"**{stored('results.json', 'np50_over_worst_np_ge150'):.2f} x**",
        "Fig. 3's fit": f"slope {stored('results.json', 'fig3/slope'):.2f}, Pearson r = {stored('results.json', 'fig3/pearson_r'):.2f} "
                        f"over all {stored('results.json', 'fig3/n_policies')} policies",
        "Fig. 3 without the diverged policy": "without the one that diverged, r = {} (Fisher 95 % interval), Spearman {:.2f}".format(
            _interval(claim_row("The surrogate's errors correlate")["shipped"]["statistics"]["value"]),
            stored("sweeps.json", "fig3/spearman_r_tracking")),
        "Fig. 3 not resolved": holds(spans(claim_row("The surrogate's errors correlate")["shipped"]["statistics"]["value"]["interval"],
                                           stored("claims.json", "strong_r")),
                                     f"r > {stored('claims.json', 'strong_r'):g} (strong): **not resolved**"),
        "Fig. 3 inverted": f"surrogate = {stored('sweeps.json', 'fig3/surrogate_slope'):.2f} x robot",
        "two seeds": f"({row('augmented'):.2f} against {stored('ablation.json', 'rows/augmented_seed1/summary/average/position_mm'):.2f} mm",
        "the slope again": f"(slope {stored('results.json', 'fig3/slope'):.2f}: the robot's error is about "
                           f"{stored('results.json', 'fig3/slope'):.2f} x",
        "oracle grid": " / ".join(oracle_tuning(n) for n in ("sigma3_T0.1", "sigma6_T0.1", "sigma6_T0.3", "sigma12_T0.1")) + " mm",
        "oracle beyond the grid": f"sigma 1.5 gave {oracle_tuning('sigma1.5_T0.1')} mm, temperature 0.03 "
                                  f"{oracle_tuning('sigma3_T0.03')} mm and two MPPI iterations per control step "
                                  f"{oracle_tuning('sigma3_T0.1_2iterations')} mm",
        "more samples": f"(K = 64: {oracle_run('samples_x2')}",
        "shorter horizon": f"({oracle_run('horizon_half')}",
        "longer horizon": f"({oracle_run('horizon_x2')}",
        "surrogate MPC tuning": mpc + " mm",
        # the numbers with one decimal
        "every interval below 0.6": below(0.6, [stored("seeds.json", f"statistics/letters/ratios/augmented_over_dataset_ref/{s}")
                                                ["interval"][1] for s in SPEED_KEYS], "every 95 % interval below 0.6"),
        "the Jacobian's growth": f"({best[0]:.1f} to {best[2]:.1f} mm)",
        "the policy's growth": f"({row('augmented', '23.0'):.1f} to {row('augmented', '58.0'):.1f} mm)",
        "orientation against the hybrid": "{} ({} against {} deg)".format(
            " / ".join(str(stored("table1.json", f"checks/{s}/orientation_below_jacobian")) for s in SPEED_KEYS),
            " / ".join(f"{row('augmented', s, 'orientation_deg'):.1f}" for s in SPEED_KEYS),
            " / ".join(f"{row('jacobian_hybrid', s, 'orientation_deg'):.1f}" for s in SPEED_KEYS)),
        "the reach": "augmented {:.1f} mm, Dataset ref {:.1f} mm, the hybrid Jacobian {:.1f} mm ({:.1f} mm tuned for "
                     "position)".format(*(row(n, "average", "reach_position_mm") for n in
                                          ("augmented", "non_augmented", "jacobian_hybrid", "jacobian_hybrid_position"))),
        "starts near the data": f"within {start_from_data:.1f} mm of a logged tip",
        "Table I flatters": f"flatters it by about {seeds_mean - row('augmented'):.1f} mm",
        "the policies' setpoint hold": "augmented {:.1f} mm / {:.1f} mm/s ({:.1f} mm from the setpoint), Dataset ref {:.1f} / "
                                       "{:.1f} ({:.1f} mm from the setpoint)".format(
            *(hold[n][k] for n in ("augmented", "non_augmented")
              for k in ("tail_peak_to_peak_mm", "tail_speed_rms_mm_s", "tail_error_mm"))),
        "the cycles": f"feedback-only at K = 20 /s by {hold['feedback', 20.0]['tail_peak_to_peak_mm']:.1f} mm, the hybrid "
                      f"at K = 10 /s by {hold['hybrid', 10.0]['tail_peak_to_peak_mm']:.1f} mm",
        "Fig. 5 on the robot": curve("n_p_curve_mm"), "Fig. 5 on the surrogate": curve("n_p_curve_on_surrogate_mm"),
        "Fig. 4 on the robot": curve("n_r_curve_mm"), "Fig. 4 on the surrogate": curve("n_r_curve_on_surrogate_mm"),
        "more samples, relative": f"{100 * stored('oracle.json', 'relative_change/samples_x2'):.1f} %",
        "shorter horizon at 58": f"{stored('oracle.json', 'runs/horizon_half/summary/58.0/position_mm'):.1f} mm at 58 mm/s",
        "surrogate MPC's runs": f"at {min(mpc_runs):.1f}-{max(mpc_runs):.1f} mm",
        # the verdicts, quoted only while their intervals bear them out
        "about half or less": holds(all(ratio("augmented_over_dataset_ref", s)["interval"][1] < 0.6 for s in SPEED_KEYS),
                                    "**At the shipped N_p = 100 augmentation cuts the error to about half or less** at "
                                    "every speed"),
        "the paper's ratios inside": holds(all(spans(ratio("augmented_over_dataset_ref", s)["interval"], p)
                                               for s, p in zip(SPEED_KEYS, paper_ratios)),
                                           "The paper's ratios (" + " / ".join(f"{p:.2f}" for p in paper_ratios)
                                           + ") lie inside every interval"),
        "augmented / best Jacobian over seeds": " / ".join(f"{jacobian_seeds[s]['point']:.2f}" for s in SPEED_KEYS)
                                                + ", the interval at 58 mm/s [{:.2f}, {:.2f}]".format(*jacobian_seeds["58.0"]["interval"]),
        "the error over speed": "{}, the paper's {} (at N_p = 250 here {})".format(
            _interval(speed_claim["shipped"]["statistics"]["value"]), speed_claim["paper"],
            _interval(speed_claim["paper_np"]["statistics"]["value"])),
        "Dataset ref over speed": "from {:.1f} to {:.1f} mm (23 to 58 mm/s)".format(
            *(stored("seeds.json", f"statistics/letters/arms/non_augmented/position_mm/{s}/mean") for s in ("23.0", "58.0"))),
        "alpha margins": f"({margin('augmented')}, {margin('non_augmented')} mm)",
        "alpha a third": holds(all(abs(3 * stored("seed_tuning.json", f"choice/{arm}/chosen")
                                       - stored("seed_tuning.json", f"choice/{arm}/reference/alpha")) < 1e-6
                                   for arm in ("augmented", "non_augmented")),
                               "each arm's chosen alpha is a third of its shipped value"),
        "N_p = 100 on the tuning set": "({:.2f} against {:.2f} mm for the augmented policy, {:.2f} against {:.2f} mm for "
                                       "Dataset ref)".format(*(v for arm in ("augmented", "non_augmented") for v in (
            stored("seed_tuning.json", f"choice/{arm}/reference/mean"),
            stored("seed_tuning.json", f"choice/{arm}/candidates")[f"{stored('seed_tuning.json', f'choice/{arm}/chosen'):g}"]["mean"]))),
        "position-only on the tuning set": holds(max(stored("seed_tuning.json", "choice/position_only/reference/per_seed"))
                                                 < min(stored("seed_tuning.json", "choice/position_only/candidates")["0.0001"]["per_seed"]),
                                                 "by more than the seeds' spread ({:.2f} against {:.2f} mm)".format(
            stored("seed_tuning.json", "choice/position_only/reference/mean"),
            stored("seed_tuning.json", "choice/position_only/candidates")["0.0001"]["mean"])),
        "position-only beta stays": holds(stored("seed_tuning.json", "choice/position_only/chosen")
                                          == config.SHIPPED["position_only"].train.motion_weight,
                                          "The position-only policy's beta stays at 1e-4 at N_p = 250"),
        "measured poses over seeds": "do not track at N_p = 100 ({}, five seeds). At N_p = 250 they track ({})".format(
            seed_mean("measured_ref"), seed_mean("measured_ref_np250")),
        "the hold profile": "{:.1f} mm at 8 s, the mean over the five letters' first poses".format(
            stored("start.json", "controllers/augmented/error_at_hold_s_mm")),
        "failed holds over seeds": "in {} of {} of Table I's runs, at {} of its {} seeds; Dataset ref in {} of {}".format(
            failed["augmented"]["failed_holds"], failed["augmented"]["runs"], failed["augmented"]["seeds_with_a_failed_hold"],
            len(failed["augmented"]["seeds"]), failed["non_augmented"]["failed_holds"], failed["non_augmented"]["runs"]),
        "N_p = 250 at the lower speeds": holds([ratio("augmented_over_dataset_ref_np250", s)["interval"][1] < 1
                                                for s in SPEED_KEYS] == [True, True, False],
                                               "the interval at 58 mm/s reaching above 1"),
        "N_p = 250 not on the family": holds(spans_one(stored("seeds.json", "statistics/family/ratios/augmented_over_dataset_ref_np250/average/interval")),
                                             "not resolved: there the two track alike"),
        "less data still pays": holds(all(stored("diversity.json", f"statistics/{t}/ratios/third_of_sessions/average")
                                          ["interval"][1] < 1 for t in ("letters", "family")),
                                      "**Less data, the same coverage: augmentation still pays.**"),
        "one path type can hurt": holds(stored("diversity.json", "statistics/family/ratios/circles/average")
                                        ["interval"][0] > 1, "**One path type: augmentation can hurt.**"),
        "surrogate MPC on B": "(" + " / ".join(f"{mpc_b[s]:.1f}" for s in (23.0, 38.0, 58.0)) + " mm)",
    }


# Numbers of docs/results.md with no stored file: printed by a command whose output the repository does not keep
# ("The full retrain": a retrain's weights and errors against the shipped ones; the kernel comparison,
# `benchmarks/cross_kernel.py`), and the encoder count (a robot constant, `RobotParams`). Listed so that no new one
# joins them unnoticed.
RESULTS_UNSTORED = {"0.034", "0.05", "0.21739", "0.21728", "0.24475", "0.24521", "17.69", "12.80", "29.34", "26.93",
                    "8.75", "8.06", "145.27", "214.04", "11.89", "16.53", "0.34", "0.09", "0.005", "0.4",
                    "13.8", "2.5", "1.2", "2.4", "0.2", "1.5"}  # and timings (min, s)
RESULTS_CRITERIA = {"0.6", "0.7", "0.8", "0.3", "0.5", "0.1"}  # targets, thresholds, settings (damping, temperature)


def test_every_number_of_results_prose_is_a_stored_one():
    """As README's: each quote of docs/results.md is its stored value, and no number there is without a source
    (but RESULTS_UNSTORED, the one-off retrain's)."""
    text, quotes = prose("docs/results.md"), results_quotes()
    missing = {what: quote for what, quote in quotes.items() if quote not in text}
    assert not missing, f"docs/results.md: quote these as figures/ has them: {missing}"
    known = [*quotes.values(), *seed_quotes().values(), *diversity_quotes().values()]  # the last two: also in its
    #   drawn tables (their drawings are tested in test_docs.py)
    loose = unquoted(text, known, PAPER_NUMBERS | RESULTS_UNSTORED | RESULTS_CRITERIA, ANY_NUMBER)
    assert not loose, f"docs/results.md: numbers with no stored source in results_quotes(): {loose}"


def tuning_quotes() -> dict:
    """{what: text} of every measured number docs/tuning.md's prose quotes, from the tuning records (figures/
    *_tuning.json, jacobian_sweep.json, seed_tuning.json) and Table I."""
    sweep = stored("jacobian_sweep.json", "")

    def jac(row, orientation=True):
        text = f"{row['position_mm']:.2f} mm"
        return text + (f" / {row['orientation_deg']:.2f} deg" if orientation else "")

    def record(name, field):
        """{candidate: average summary} of figures/<name>_tuning.json."""
        return {r[field]: r for r in stored(f"{name}_tuning.json", "rows")}

    def listing(rows, labels=None, unit=""):
        """'candidate: error' for each candidate, as the steps list them (labels: how a candidate is written)."""
        labels = labels or {}
        return {f"{k}": f"{labels.get(k, f'{k:g}')}: {r['average']['position_mm']:.2f}{unit}" for k, r in rows.items()}

    def speeds(row):
        return " / ".join(f"{row[s]['position_mm']:.1f}" for s in SPEED_KEYS)

    alpha = record("action_weight", "action_weight")
    dr = record("dataset_ref_action_weight", "action_weight")
    horizon = record("horizon", "horizon_steps")
    beta = record("motion_weight", "motion_weight")
    orientation = record("orientation_amplitude", "orientation_amplitude_rad")
    scale = record("position_scale", "position_scale")
    mask = record("mask_probability", "mask_probability")
    choice = stored("seed_tuning.json", "choice")
    shipped_choice = stored("seed_tuning.json", "shipped_choice")
    dr_best = stored("dataset_ref_action_weight_tuning.json", "best_action_weight")  # the screen's one-seed choice
    references = [choice[arm]["reference"]["mean"] for arm in ("augmented", "non_augmented")]
    chosen = [choice[arm]["candidates"][f"{choice[arm]['chosen']:g}"]["mean"] for arm in ("augmented", "non_augmented")]
    feedforward_58 = min(r["position_mm"] for r in sweep["rows"] if r["mode"] == "feedforward" and r["speed_mm_s"] == 58.0)
    quotes = {
        "hybrid, one setting": f"({jac(sweep['best']['hybrid'])} on the set)",
        "feedback-only, one setting": f"({jac(sweep['best']['feedback'])})",
        "hybrid, for position": f"(hybrid {jac(sweep['best_position']['hybrid'])})",
        "per speed, 23": f"({jac(sweep['best_per_speed']['23.0'], False)} on the set)",
        "per speed, 38": f"({jac(sweep['best_per_speed']['38.0'], False)}) by the pose cost",
        "per speed, 38, position": f"({jac(sweep['best_position_per_speed']['38.0'], False)}) by position",
        "per speed, 58": f"({jac(sweep['best_per_speed']['58.0'], False)} / "
                         f"{jac(sweep['best_position_per_speed']['58.0'], False)})",
        "feedforward at 58": f"K = 0, is {feedforward_58:.2f} mm",
        "letters at 58": f"{stored('table1.json', 'rows/jacobian_per_speed/58.0/position_mm'):.2f} mm, the one setting at "
                         f"{stored('table1.json', 'rows/jacobian_hybrid/58.0/position_mm'):.2f} mm",
        "alpha's chosen": f"**{config.SHIPPED_HORIZON.augmented_action_weight:g}: {alpha[config.SHIPPED_HORIZON.augmented_action_weight]['average']['position_mm']:.2f} mm** "
                          f"({speeds(alpha[config.SHIPPED_HORIZON.augmented_action_weight])}; "
                          f"{alpha[config.SHIPPED_HORIZON.augmented_action_weight]['average']['orientation_deg']:.2f} deg)",
        "alpha = 0": f"({alpha[0.0]['average']['position_mm']:.2f} mm) but never chosen",
        "smoothness": f"changes by {alpha[0.0]['average']['smoothness_mm_s']:.2f} mm/s per step on average "
                      f"(`smoothness_mm_s`), against {alpha[0.001111]['average']['smoothness_mm_s']:.2f} at 0.001111 and "
                      f"{alpha[0.1111]['average']['smoothness_mm_s']:.2f} at 0.1111",
        "Dataset Ref's screen": f"**{dr_best:g}: {dr[dr_best]['average']['position_mm']:.2f} mm** "
                                f"({speeds(dr[dr_best])}; {dr[dr_best]['average']['orientation_deg']:.2f} deg)",
        "Dataset Ref over seeds": "averages {:.2f} mm over the three seeds against {:.2f} mm at the shipped {:g}".format(
            shipped_choice["non_augmented"]["candidates"][f"{dr_best:g}"]["mean"],
            shipped_choice["non_augmented"]["candidates"][f"{config.SHIPPED_HORIZON.unperturbed_action_weight:g}"]["mean"],
            config.SHIPPED_HORIZON.unperturbed_action_weight),
        "shipped over seeds": holds(all(abs(shipped_choice[arm]["chosen"] - seed_tuning.shipped_value(arm)) < 1e-9
                                        and not shipped_choice[arm]["at_edge"] for arm in shipped_choice),
                                    "No edge won: the shipped values are the choices, each inside its grid"),
        "Dataset Ref at 0": f"0 (not a choice): {dr[0.0]['average']['position_mm']:.2f}",
        "N_p": f"**100 steps: {horizon[100]['average']['position_mm']:.2f} mm**; 250 steps (the paper's): "
               f"{horizon[250]['average']['position_mm']:.2f} mm ({speeds(horizon[250])}; "
               f"{horizon[250]['average']['orientation_deg']:.2f} deg)",
        "beta = 0": f"0: {beta[0.0]['average']['position_mm']:.2f} mm ({beta[0.0]['average']['orientation_deg']:.2f} deg",
        "beta chosen": f"**1e-4: {beta[0.0001]['average']['position_mm']:.2f} mm** ({speeds(beta[0.0001])})",
        "orientation chosen": f"**0.1 rad (the paper's): {orientation[0.1]['average']['position_mm']:.2f} mm** "
                              f"({orientation[0.1]['average']['orientation_deg']:.2f} deg)",
        "scale chosen": f"**1 (the paper's 20 / 25 / 20 mm): {scale[1.0]['average']['position_mm']:.2f} mm**",
        "mask chosen": f"**0.5 (the authors' code's; the paper gives none): {mask[0.5]['average']['position_mm']:.2f} mm**",
        "seed-tuning margins": f"({margin('augmented')} and {margin('non_augmented')} mm)",
        "beta over seeds": "{:.2f} mm against {:.2f} mm at 1e-3 and {:.2f} mm at 1e-5".format(
            *(choice["position_only"]["candidates"][b]["mean"] for b in ("0.0001", "0.001", "1e-05"))),
        "beta over seeds, chosen": holds(choice["position_only"]["chosen"] == config.SHIPPED["position_only"].train.motion_weight
                                         and not choice["position_only"]["at_edge"], "The shipped 1e-4 stays, inside the grid"),
        "position-only at N_p = 100": "better over the same seeds, by more than the seeds' spread: {:.2f} mm against "
                                      "{:.2f} mm".format(choice["position_only"]["reference"]["mean"],
                                                         choice["position_only"]["candidates"]["0.0001"]["mean"]),
        "by more than the spread": holds(max(choice["position_only"]["reference"]["per_seed"])
                                         < min(choice["position_only"]["candidates"]["0.0001"]["per_seed"]),
                                         "by more than the seeds' spread"),
        "the N_p = 100 reference": "{:.2f} mm for the augmented policy and {:.2f} mm for Dataset Ref, against the chosen "
                                   "{:.2f} and {:.2f} mm at N_p = 250, lower by {:.2f} and {:.2f} mm".format(
            *references, *chosen, *(r - c for r, c in zip(references, chosen))),
    }
    skip = {0.0, config.SHIPPED_HORIZON.augmented_action_weight}
    quotes |= {f"alpha {k}": v for k, v in listing({k: r for k, r in alpha.items() if k not in skip},
                                                   {1.11111: "10/9 (the authors')"}, " mm").items()}
    quotes |= {f"Dataset Ref alpha {k}": v for k, v in listing(
        {k: r for k, r in dr.items() if k not in {0.0, dr_best}}, {1.11111: "10/9"}).items()}
    quotes |= {f"beta {k}": v for k, v in listing({k: r for k, r in beta.items() if k not in {0.0, 0.0001}},
                                                  {1e-05: "1e-5", 0.001: "1e-3", 0.01: "1e-2"}, " mm").items()}
    for name, rows, chosen, unit in (("orientation", orientation, 0.1, " rad"), ("scale", scale, 1.0, ""),
                                     ("mask", mask, 0.5, "")):
        for k, r in rows.items():
            if k != chosen:
                label = {("mask", 1.0): "1 (always follow the moving path)"}.get((name, k), f"{k:g}{unit}" if k else "0")
                quotes[f"{name} {k}"] = f"{label}: {r['average']['position_mm']:.2f} mm"
    for k in (0.05, 0.0):
        quotes[f"orientation {k}"] += f" ({orientation[k]['average']['orientation_deg']:.2f} deg)"
    return quotes


# Numbers of docs/tuning.md with no stored file (printed, not stored): the seed spread of `research/amortisation.py`.
TUNING_UNSTORED = {"6.55", "20.38"}


def test_every_number_of_tuning_prose_is_a_stored_one():
    """As README's: each quote of docs/tuning.md is its record's value, and no number there is without a source."""
    text, quotes = prose("docs/tuning.md"), tuning_quotes()
    missing = {what: quote for what, quote in quotes.items() if quote not in text}
    assert not missing, f"docs/tuning.md: quote these as figures/ has them: {missing}"
    candidates = {f"{a:.10f}".rstrip("0") for arm in ("augmented", "non_augmented")  # inputs, not measurements
                  for a in map(float, stored("seed_tuning.json", f"choice/{arm}/candidates"))}
    candidates |= {f"{r['action_weight']:g}" for r in stored("action_weight_tuning.json", "rows")}
    loose = unquoted(text, quotes.values(), TUNING_UNSTORED | candidates)
    assert not loose, f"docs/tuning.md: numbers with no stored source in tuning_quotes(): {loose}"


def method_quotes() -> dict:
    """{what: text} of docs/method.md's measured numbers: the surrogate's (figures/surrogate_horizon.json) and the
    tuning steps' (their records), the shipped values from config."""
    models = stored("surrogate_horizon.json", "summary/models")
    gru, mlp = models["GRU surrogate (eq. 1)"], models["memoryless MLP"]

    def error(name, field, value):
        rows = {r[field]: r for r in stored(f"{name}_tuning.json", "rows")}
        return f"{rows[value]['average']['position_mm']:.2f}"

    shipped = error("action_weight", "action_weight", config.SHIPPED_HORIZON.augmented_action_weight)
    return {
        "50-step ratio": f"{stored('surrogate_horizon.json', 'summary/ratio_50_to_best_baseline'):.2f} x the best baseline's",
        "free-run ratio": f"{gru['long_run_position_mm'] / mlp['long_run_position_mm']:.2f} x the MLP's",
        "training sessions": f"**{stored('surrogate_horizon.json', 'summary/ratio_50_training_sessions'):.2f}** (GRU "
                             f"{gru['train_position_mm_50']:.2f} mm, MLP {mlp['train_position_mm_50']:.2f} mm",
        "alpha": f"**{config.SHIPPED_HORIZON.augmented_action_weight:g}**",
        "10/9": f"{error('action_weight', 'action_weight', 1.11111)} against {shipped} mm",
        "alpha = 0": f"alpha = 0 is measured, {error('action_weight', 'action_weight', 0.0)} mm",
        "Dataset Ref's alpha": f"**{config.SHIPPED_HORIZON.unperturbed_action_weight:g}**",
        "N_p": f"{error('horizon', 'horizon_steps', 250)} against {error('horizon', 'horizon_steps', 100)} mm",
        "beta": f"{error('motion_weight', 'motion_weight', 0.0)} against {error('motion_weight', 'motion_weight', 0.0001)} mm",
        "mask": f"0.75: {error('mask_probability', 'mask_probability', 0.75)} mm",
    }


# Numbers of docs/method.md with no stored file: timings printed by `benchmarks/` scripts and a surrogate's
# training time (its checkpoint's metadata), and configuration values (augmentation defaults, a grid value).
METHOD_UNSTORED = {"0.18", "0.054", "0.008", "0.52", "0.57", "0.065", "2.03", "1.07", "0.21", "0.23", "0.25", "0.26",
                   "0.35", "1.00", "0.94", "0.19", "0.55", "1.87", "0.54", "0.001", "0.75"}


def test_every_number_of_method_prose_is_a_stored_one():
    """As README's, for docs/method.md."""
    text, quotes = prose("docs/method.md"), method_quotes()
    missing = {what: quote for what, quote in quotes.items() if quote not in text}
    assert not missing, f"docs/method.md: quote these as figures/ has them: {missing}"
    loose = unquoted(text, quotes.values(), METHOD_UNSTORED)
    assert not loose, f"docs/method.md: numbers with no stored source in method_quotes(): {loose}"


def test_every_number_of_robot_md_is_a_robot_constant_or_a_stored_one():
    """docs/robot.md's numbers with two decimals: the robot's own constants (RobotParams) and its calibration
    (figures/calibration.json)."""
    from tdcr_lite.robot import RobotParams

    params = RobotParams()
    text = prose("docs/robot.md")
    quotes = [f"four widths, {params.play_widths_mm[0]:.2f}-{params.play_widths_mm[-1]:.1f} mm",
              f"exp(-{params.capstan_per_rad:.2f} x bend)", f"zeta {params.mode_damping_ratio:.2f}",
              f"**{stored('calibration.json', 'numbers/lag_time_constant_s'):.2f} s**",
              "tracks the tuning set at " + per_speed("jacobian_sweep.json", "best_per_speed/{}/position_mm") + " mm"]
    missing = [q for q in quotes if q not in text]
    assert not missing, f"docs/robot.md: quote these as the robot has them: {missing}"
    assert not unquoted(text, quotes)


def max_mean_spread() -> float:
    """The largest relative move of a seed mean of the N_p = 250 pair on another kernel path."""
    return max(kernel_spread(a, "mean") for a in ("augmented_np250", "non_augmented_np250"))


def findings_quotes() -> dict:
    """{what: text} of docs/findings.md's numbers that the package's stages store: its summary and section 1 (the
    augmentation), and section 3's shipped surrogate. Sections 2-5 otherwise quote what `research/` scripts print."""
    readme = stored_quotes()
    start = stored("start.json", "controllers")
    reach = {n: stored("table1.json", f"rows/{n}/average/reach_position_mm") for n in
             ("augmented", "non_augmented", "jacobian_hybrid", "jacobian_hybrid_position")}
    mask = {r["mask_probability"]: r["average"]["position_mm"] for r in stored("mask_probability_tuning.json", "rows")}
    models = stored("surrogate_horizon.json", "summary/models")
    gru, mlp = models["GRU surrogate (eq. 1)"], models["memoryless MLP"]
    pick = ("headline ratio", "N_p = 250 ratio", "a third of the sessions, letters", "a third of the sessions, family",
            "circles only, family", "augmented mean", "Dataset Ref mean", "headline ratio, second robot",
            "headline ratio, family", "held difference, letters", "held difference, family", "N_p = 250 augmented",
            "N_p = 250 Dataset Ref", "measured poses, N_p = 100", "measured poses, N_p = 250",
            "every interval below 0.6", "commanded references ratio", "memoryless ratio", "no h_t ratio",
            "N_p = 250 ratio, second robot", "N_p = 250 ratio, family", "N_p = 250 ratio, N_p = 100 alphas")
    quotes = {**{what: readme[what] for what in pick}, **diversity_quotes()}
    quotes |= {
        "the shipped N_p's seed mean": "against {mean:.2f} [{interval[0]:.2f}, {interval[1]:.2f}] for the shipped".format(
            **stored("seeds.json", "statistics/letters/arms/augmented/position_mm/average")),
        "breakdown, all runs": f"against {stored('seed_breakdown.json', 'sets/letters/groups/all/difference/all_mm'):.2f} and "
                               f"{stored('seed_breakdown.json', 'sets/family/groups/all/difference/all_mm'):.2f} mm over all runs",
        "measured poses helped at N_p = 250": f"({seed_ratio('augmented_over_measured_ref_np250')})",
        "diversity, shipped": f"against {diversity_ratio('letters', 'shipped')} and {diversity_ratio('family', 'shipped')}",
        "circles, letters": f"({diversity_ratio('letters', 'circles')})",
        "commanded references": seed_mean("commanded_augmented"),
        "memoryless": seed_mean("augmented_memoryless"), "no h_t": seed_mean("augmented_no_state"),
        "relative": f"{seed_mean('augmented_relative')}, {seed_ratio('augmented_relative_over_augmented')} x",
        "Dataset Ref relative": f"{seed_mean('non_augmented_relative')}, {seed_ratio('non_augmented_relative_over_dataset_ref')}",
        **{f"{arm} at N_p = 250": f"{seed_mean(arm)}, {seed_ratio(ratio)}" for arm, ratio in (
            ("commanded_augmented_np250", "commanded_augmented_over_augmented_np250"),
            ("augmented_memoryless_np250", "augmented_memoryless_over_augmented_np250"),
            ("augmented_no_state_np250", "augmented_no_state_over_augmented_np250"),
            ("augmented_relative_np250", "augmented_relative_over_augmented_np250"),
            ("non_augmented_relative_np250", "non_augmented_relative_over_dataset_ref_np250"))},
        "N_p = 100 only": holds(spans_one(stored("seeds.json", f"statistics/letters/ratios/{NO_STATE_NP250}/average/interval"))
                                and stored("seeds.json", "statistics/letters/ratios/augmented_no_state_over_augmented/average/interval")[0] > 1,
                                "**So \"h_t matters\" is resolved at N_p = 100 only"),
        "N_p = 250 on the family": holds(spans_one(stored("seeds.json", "statistics/family/ratios/augmented_over_dataset_ref_np250/average/interval")),
                                         "and not resolved on the held-out family"),
        "the start, augmented": "within {closest_mm:.1f} mm after {closest_at_s:.1f} s and stays within about "
                                "{final_error_mm:.1f} mm for 16 s".format(**start["augmented"]),
        "the start, Dataset Ref": "within {closest_mm:.1f} mm after {closest_at_s:.1f} s, {final_error_mm:.1f} mm after "
                                  "16 s".format(**start["non_augmented"]),
        "the reach": f"augmented policy is {reach['augmented']:.1f} mm off, Dataset Ref {reach['non_augmented']:.1f} mm, "
                     f"the hybrid Jacobian {reach['jacobian_hybrid']:.1f} mm (it cycles at the gain its sweep picks; "
                     f"{reach['jacobian_hybrid_position']:.1f} mm when tuned",
        "the mask": f"error was {mask[0.75] / mask[0.5]:.1f} x higher",
        "the shipped surrogate": f"{gru['position_mm_50']:.2f} mm, {stored('surrogate_horizon.json', 'summary/ratio_50_to_best_baseline'):.2f} x "
                                 f"the memoryless MLP's {mlp['position_mm_50']:.2f} mm (target 0.5 x); on the sessions they "
                                 f"were trained on {stored('surrogate_horizon.json', 'summary/ratio_50_training_sessions'):.2f} x "
                                 f"({gru['train_position_mm_50']:.2f} against {mlp['train_position_mm_50']:.2f} mm)",
    }
    # section 5: the policy against the floor and the best Jacobian (issue's target), from the stored files
    floor = [stored("oracle.json", f"runs/chosen/summary/{s}/position_mm") for s in SPEED_KEYS]
    best = [stored("table1.json", f"rows/{stored('table1.json', f'checks/{s}/best_jacobian')}/{s}/position_mm")
            for s in SPEED_KEYS]
    mpc = [stored("surrogate_mpc.json", f"chosen/summary/{s}/position_mm") for s in SPEED_KEYS]

    def seed_means(arm):
        return [stored("seeds.json", f"statistics/letters/arms/{arm}/position_mm/{s}/mean") for s in SPEED_KEYS]

    def over(values, by, digits):
        return " / ".join(f"{v / b:.{digits}f}" for v, b in zip(values, by))

    long, short = seed_means("augmented_np250_np100_alpha"), seed_means("augmented")  # the lever: N_p alone
    tuned = seed_means("augmented_np250")  # N_p = 250 at the alpha chosen there
    arm = "statistics/letters/arms/augmented_np250_np100_alpha/position_mm"
    others = [kernel_spread(arm) for arm in ("commanded_augmented_np250", "non_augmented_relative_np250",
                                             "augmented_no_state_np250", "augmented_memoryless_np250",
                                             "augmented_relative_np250", "augmented_np250_np100_alpha")]
    ratio = stored("seed_kernel_spread.json", "ratios/augmented_over_dataset_ref_np250/point")
    quotes |= {
        "across kernels at N_p = 100": f"repeat to {sci(max(kernel_spread(a) for a in ('augmented', 'non_augmented')))}"
                                       f" at most (relative; median {sci(kernel_spread('augmented', 'run_median_relative'))}",
        "across kernels at N_p = 250": f"moves by up to {percent(kernel_spread('augmented_np250'), 1)} (median "
                                       f"{percent(kernel_spread('augmented_np250', 'run_median_relative'), 2)}) and of "
                                       f"Dataset Ref by up to {percent(kernel_spread('non_augmented_np250'), 2)}",
        "the other rows across kernels": f"by {percent(min(others), 2)} to {percent(max(others), 1)}, the measured "
                                         f"poses' by {sci(kernel_spread('measured_ref_np250'))}",
        "the means across kernels": f"at most {percent(max_mean_spread(), 2)} and the pair's ratio by {percent(ratio, 2)}",
        "N_p = 250 alone": f"Over five seeds it tracks at {seed_mean('augmented_np250_np100_alpha')}",
        "N_p = 250 with its alpha": f"({seed_mean('augmented_np250')} with alpha chosen again at N_p = 250)",
        "N_p = 250 alone, per speed": "Per speed on the letters, " + " / ".join(
            "{mean:.2f} [{interval[0]:.2f}, {interval[1]:.2f}]".format(**stored("seeds.json", f"{arm}/{s}"))
            for s in SPEED_KEYS) + " mm",
        "tuned against the floor": f"{seed_mean('augmented_np250')} on the letters: {over(tuned, floor, 1)} x the floor "
                                   f"and {over(tuned, best, 2)} x the best Jacobian",
        "the floor": " / ".join(f"{v:.2f}" for v in floor) + " mm",
        "x the floor": f"that is {over(long, floor, 1)} x the floor, where the shipped seed mean is {over(short, floor, 1)} x",
        "the best Jacobian": "(" + " / ".join(f"{v:.2f}" for v in best) + " mm, `figures/table1.md`) "
                             + over(long, best, 2) + " x, where the shipped mean is " + over(short, best, 2) + " x",
        "beats the surrogate MPC": holds(all(a < m for a, m in zip(long, mpc)),
                                         "it beats the same MPPI planning through the surrogate ("
                                         + " / ".join(f"{v:.2f}" for v in mpc) + " mm) at every speed"),
    }
    return quotes


def test_the_numbers_of_findings_that_stages_store_are_the_stored_ones():
    """docs/findings.md's summary and section 1 quote only stored numbers (as README's), and section 3 the shipped
    surrogate's. Its lever studies (sections 2-6) quote `research/` scripts' printed output, which no file stores;
    each names its command."""
    text = prose("docs/findings.md")
    quotes = findings_quotes()
    missing = {what: quote for what, quote in quotes.items() if quote not in text}
    assert not missing, f"docs/findings.md: quote these as figures/ has them: {missing}"
    stored_part = text[:text.index("## 2. The Jacobian")]
    loose = unquoted(stored_part, quotes.values(), PAPER_NUMBERS | {"0.5", "0.75"}, ANY_NUMBER)
    assert not loose, f"docs/findings.md summary and section 1: numbers with no stored source: {loose}"


def markdown_text(notebook: str) -> str:
    """A notebook's markdown cells, line breaks as spaces."""
    cells = json.loads((ROOT / "notebooks" / notebook).read_text())["cells"]
    return " ".join(" ".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown").split())


def test_the_numbers_the_notebooks_say_are_the_robots_the_configs_or_the_stored_ones():
    """What the course's markdown states with decimals: the robot's constants, the shipped configuration, the
    paper's numbers, or a stored result (a notebook's computed numbers are its outputs, which nbval compares)."""
    from tdcr_lite.augmentation import AugmentationConfig
    from tdcr_lite.robot import RobotParams

    params, aug = RobotParams(), AugmentationConfig()
    per_seed = stored("seeds.json", "statistics/letters/arms/augmented/position_mm/38.0/per_seed")  # Fig. 4's speed
    screen = stored("dataset_ref_action_weight_tuning.json", "best_action_weight")
    over_seeds = stored("seed_tuning.json", "shipped_choice/non_augmented/chosen")
    quotes = {
        "00_meet_the_robot.ipynb": [f"under-damped mode ({params.mode_frequency_hz:g} Hz) plus a slow creep "
                                    f"({params.creep_time_constant_s:g} s)"],
        "03_reference_augmentation.ipynb": [f"$P(M_d = 1)$ = {config.SHIPPED['augmented'].train.augmentation.mask_probability:g}"],
        "04_train_the_policy.ipynb": ["beta = 0 tracks at {:.2f} mm, against {:.2f} mm at".format(
            *(next(r["average"]["position_mm"] for r in stored("motion_weight_tuning.json", "rows")
                   if r["motion_weight"] == w) for w in (0.0, config.SHIPPED["position_only"].train.motion_weight)))],
        "05_reproduce_the_paper.ipynb": [f"At 38 mm/s the augmented policy's ten seeds span {min(per_seed):.2f}-{max(per_seed):.2f} mm",
                                         f"{stored('sweeps.json', 'paper_fig5_mm/50'):.2f} mm at N_p = 50",
                                         holds(screen != config.SHIPPED_HORIZON.unperturbed_action_weight == over_seeds,
                                               f"Dataset Ref's line at {screen:g} below is its best single seed, while "
                                               f"over three seeds {over_seeds:g} wins")],
    }
    allowed = {"0.5", "0.7", "0.45", "0.001", "0.01", "0.02", "0.1", "0.25", "0.3", "6.55", "20.38"}
    #  criteria (0.7 x), the paper's slope (0.45), exercise and configuration values (sigma 0.5 mm/s, the
    #  augmentation's rates and amplitudes, damping 0.3), and research/amortisation.py's printed seed range
    assert {f"{aug.step_probability:g}", f"{aug.sine_max_hz:g}", f"{aug.bias_rad:g}"} <= allowed
    for notebook in sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb")):
        text = markdown_text(notebook)
        missing = [q for q in quotes.get(notebook, []) if q not in text]
        assert not missing, f"notebooks/{notebook}: say these as stored: {missing}"
        loose = unquoted(text, quotes.get(notebook, []), allowed, ANY_NUMBER)
        assert not loose, f"notebooks/{notebook}: numbers with no source: {loose}"


PRINTOUTS = ROOT / "research" / "printouts"
NOT_KEPT = re.compile(r"<!-- not kept: (python research/\S+\.py[^>]*?) -->(.*?)<!-- kept -->", re.S)
FINDINGS_LEVERS = {  # a lever section of docs/findings.md -> the research scripts whose kept printouts it quotes
    "2. The Jacobian baseline": ("jacobian_robot_levers",),
    "3. The surrogate against the memoryless model": ("surrogate_levers",),
    "4. The policy against the Jacobian": ("tuning_shapes",),
    "5. The policy's budget": ("amortisation", "recurrent_policy"),
    "6. Distilling the surrogate MPC": ("distill",),
}
FINDINGS_DERIVED = {"0.9", "0.02", "0.32", "0.34", "2.5"}  # differences and ratios of two quoted numbers, said
#   beside them


def printed(scripts) -> str:
    """What the scripts' kept printouts (research/printouts/<script>*.txt) hold, joined."""
    return "\n".join(p.read_text() for script in scripts for p in sorted(PRINTOUTS.glob(f"{script}*.txt")))


def findings_lever_quotes() -> dict:
    """{what: text} of the stored numbers docs/findings.md's lever sections quote beside the printouts."""
    family = dict(zip(stored("seeds.json", "statistics/family/arms/augmented/seeds"),
                      stored("seeds.json", "statistics/family/arms/augmented/position_mm/average/per_seed")))
    tuned = stored("seed_tuning.json", "choice/augmented")
    chosen = tuned["candidates"][f"{tuned['chosen']:g}"]  # the N_p = 250 choice over seeds 0-2

    def first_two(test_set):  # the N_p = 250 MLP's seeds 0 and 1: 'mean (a and b)'
        arm = f"statistics/{test_set}/arms/augmented_np250"
        per_seed = dict(zip(stored("seeds.json", f"{arm}/seeds"), stored("seeds.json", f"{arm}/position_mm/average/per_seed")))
        return f"{(per_seed[0] + per_seed[1]) / 2:.2f} ({per_seed[0]:.2f} and {per_seed[1]:.2f})"

    tuning_np250 = chosen["per_seed"][:2]
    coverage = stored("results.json", "dataset_coverage")
    letters = [coverage[n] for n in ("B", "O", "R", "T", "line")]

    def span(key):
        return f"{min(c[key] for c in letters):.1f}-{max(c[key] for c in letters):.1f}"

    hold = {r["gain_per_s"]: r["tail_peak_to_peak_mm"] for r in stored("setpoint_hold.json", "rows")
            if r["mode"] == "feedback"}
    paper_jacobian = table1.PAPER_TABLE1["jacobian_hybrid"][:3]
    fig3 = stored("sweeps.json", "evaluated/augmented")
    o38 = fig3["trajectories"].index("O@38")
    return {
        "the surrogate as the plant": f"error on O at 38 mm/s is {fig3['surrogate_mm'][o38]:.2f} mm with the surrogate as "
                                      f"the plant and {fig3['robot_mm'][o38]:.2f} mm on the robot (over the five letters "
                                      f"at 38 mm/s: {fig3['surrogate_mean_mm']:.2f} and {fig3['robot_mean_mm']:.2f} mm",
        "the calibration's Jacobian": "tracks the tuning set at "
                                      + per_speed("jacobian_sweep.json", "best_per_speed/{}/position_mm") + " mm",
        "the setpoint hold": f"feedback-only {hold[2.0]:.2f} mm peak to peak at K = 2 /s, {hold[20.0]:.2f} mm at K = 20 /s",
        "the paper's Jacobian orientation": "(" + " / ".join(f"{o:.1f}" for _, o in paper_jacobian) + " deg at 23 / 38 / "
                                            "58 mm/s)",
        "Table I against the best Jacobian": "the three speeds) is "
                                             + per_speed("table1.json", "checks/{}/position_ratio_to_best_jacobian"),
        "the letters' coverage": f"the letters {span('tip_median_mm')} and {span('motor_median_mm')} mm",
        "the commanded base on the letters": "there the commanded base tracks at "
                                             + per_speed("ablation.json", "rows/commanded_augmented/summary/{}/position_mm")
                                             + " mm against the shipped "
                                             + per_speed("ablation.json", "rows/augmented/summary/{}/position_mm"),
        "the MLP at N_p = 250, tuning set": f"against the MLP's {sum(tuning_np250) / 2:.2f}",
        "the MLP at N_p = 250, letters": f"against the same MLP seeds' {first_two('letters')}",
        "the MLP at N_p = 250, family": f"against {first_two('family')}, alike",
        "the teacher": f"worse than its teacher ({stored('surrogate_mpc.json', 'chosen/summary/average/position_mm'):.2f} mm)",
        "the MLP's family, seeds 0-4": f"against {sum(family[s] for s in range(5)) / 5:.2f} for the shipped MLP's "
                                       "seeds 0-4",
        "the MLP's family, ten seeds": f"over all ten ({seed_mean('augmented', 'family').replace(' mm', '')})",
        "the shipped tuning set": f"configuration's {tuned['reference']['mean']:.2f} on the same seeds, where N_p = 250 at "
                                  f"its alpha reaches {chosen['mean']:.2f}",
    }


def test_every_number_of_findings_lever_sections_is_printed_by_its_script_or_stored():
    """docs/findings.md's lever sections quote what their research/ scripts printed, kept in research/printouts/
    (`_levers.run_recorded`), or a stored file; a passage whose printout is not kept is marked so (`<!-- not kept:
    COMMAND -->` ... `<!-- kept -->`, said in the text beside it), and the mark goes once that printout is kept."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("research_levers", ROOT / "research" / "_levers.py")
    levers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(levers)
    raw = (ROOT / "docs/findings.md").read_text()
    for command, _ in NOT_KEPT.findall(raw):
        words = command.split(" (")[0].split()  # python research/<script>.py [arguments] (a note)
        kept = levers.printout_path(Path(words[1]).stem, words[2:])
        assert not kept.exists(), f"docs/findings.md: {command}'s printout is kept now ({kept.name})"
    lever_quotes = findings_lever_quotes()
    quotes = {**findings_quotes(), **lever_quotes}
    text = prose("docs/findings.md")
    missing = {what: quote for what, quote in lever_quotes.items() if quote not in text}
    assert not missing, f"docs/findings.md: quote these as figures/ has them: {missing}"
    for section, scripts in FINDINGS_LEVERS.items():
        kept = NOT_KEPT.sub(" ", prose("docs/findings.md", section))
        loose = unquoted(kept, [printed(scripts), *quotes.values()], PAPER_NUMBERS | FINDINGS_DERIVED, ANY_NUMBER)
        assert not loose, f"docs/findings.md section {section}: numbers in no printout of {scripts} nor stored: {loose}"
