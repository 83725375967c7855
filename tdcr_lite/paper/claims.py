"""The paper's claims against this reproduction, one row each, computed from the main job's files (never typed in):
claim | the paper | here | verdict | why, in one line | where it is measured.

A "why" names the measurement that explains the verdict (from the same files), never a guess; where nothing
measured explains it, it says so.

With the seed study (figures/seeds.json, `tdcr-lite seeds`) the augmentation row reports the ratio of the seed
means with its 95 % interval, and its verdict follows the interval, by a rule fixed before the study ran:
"reproduced" where every speed's interval lies at or below RATIO_HALVED (the paper's ratios are 0.46-0.53),
"lower, not halved" where every interval lies below 1 but one reaches above RATIO_HALVED, "not at every speed"
where an interval reaches 1, named "not resolved at any speed" where every interval holds 1 (the same verdict,
said plainly). The position-only row, with the seed study, follows the interval of the ratio position-only /
augmented (`no_worse_verdict`): "reproduced" where every speed's interval lies at or below 1,
"worse" where one lies above 1, else "not distinguishable". Rows beyond the paper compare the augmented policy
with the unperturbed measured poses, and both N_p, by the same rule as the headline."""
from __future__ import annotations

SPEEDS = ("23.0", "38.0", "58.0")
RATIO_HALVED = 0.7  # a ratio at or below this is "about half" (the paper: 0.46-0.53)


def _per_speed(values) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


def _average_mm(results: dict, name: str) -> float | None:
    row = results.get("ablation", {}).get("rows", {}).get(name)
    return None if row is None else row["summary"]["average"]["position_mm"]


def _table_row(results: dict, name: str, speed: str, key: str) -> float:
    return results["table1"]["rows"][name][speed][key]


def _falls(curve: dict, slack_mm: float = 1.0) -> bool:
    """Each larger value of the swept setting no worse than the previous one by more than slack_mm."""
    values = [curve[k] for k in sorted(curve, key=float)]
    return all(b <= a + slack_mm for a, b in zip(values, values[1:]))


def _curve(curve: dict) -> str:
    return " / ".join(f"{curve[k]:.1f}" for k in sorted(curve, key=float))


def _augmentation_why(results: dict) -> str:
    commanded, base = _average_mm(results, "commanded_augmented"), _average_mm(results, "non_augmented")
    pairs = results.get("ablation", {}).get("augmented_over_dataset_ref_all_seed_pairs", {}).get("average")
    parts = []
    if commanded is not None and base is not None:
        parts.append(f"at this seed the commanded references perturbed give {commanded:.1f} mm against "
                     f"{base:.1f}")
    if pairs:
        parts.append(f"over the {len(pairs)} pairs of two training seeds the average ratio is {min(pairs):.2f} to "
                     f"{max(pairs):.2f}")
    return "; ".join(parts) or "the ablation was not run"


def _jacobian_why(results: dict, oracle: dict | None, best: str) -> str:
    if not oracle:
        return "the floor (tdcr-lite oracle) was not run"
    jac, pol = oracle["multiples_of_the_floor"].get(best), oracle["multiples_of_the_floor"]["augmented"]
    if jac is None:
        return f"the floor has no run of {best}"
    return ("as multiples of the floor, the policy " + _per_speed(pol[k] for k in SPEEDS) + " x, " + best + " "
            + _per_speed(jac[k] for k in SPEEDS) + " x: the Jacobian's feedback is close to the floor at low speed "
            "and lags at 58 mm/s, the policy is furthest from it at low speed")


def seed_verdict(intervals: list) -> str:
    """The augmentation row's verdict from the ratio's 95 % intervals [(low, high)] per speed (module docstring)."""
    if all(high <= RATIO_HALVED for _, high in intervals):
        return "reproduced"
    if all(high < 1 for _, high in intervals):
        return "lower, not halved"
    if all(low <= 1 <= high for low, high in intervals):
        return "not resolved at any speed"
    return "not at every speed"


def no_worse_verdict(intervals: list) -> str:
    """The position-only row's verdict from the ratio position-only / augmented's 95 % intervals per speed."""
    if all(high <= 1 for _, high in intervals):
        return "reproduced"
    return "worse" if any(low > 1 for low, _ in intervals) else "not distinguishable"


def _ratio_here(ratio: dict) -> str:
    return " / ".join(f"{ratio[k]['point']:.2f} [{ratio[k]['interval'][0]:.2f}, {ratio[k]['interval'][1]:.2f}]"
                      for k in SPEEDS)


def _arm_mean(arms: dict, arm: str) -> str:
    a = arms[arm]["position_mm"]["average"]
    return f"{a['mean']:.1f} mm [{a['interval'][0]:.1f}, {a['interval'][1]:.1f}] over {len(arms[arm]['seeds'])} seeds"


BEYOND_VERDICT = {"reproduced": "halved or better"}  # a row the paper does not have reproduces nothing


def _seed_ratio_rows(seeds: dict) -> list:
    """The rows the seed study adds beyond the headline: position-only against the augmented policy, and (not in
    the paper) the augmented policy against the unperturbed measured poses at both N_p and against Dataset Ref at
    the paper's N_p = 250, at the alphas chosen there and at those chosen at N_p = 100."""
    stats = seeds["statistics"]["letters"]
    ratios, arms, out = stats["ratios"], stats["arms"], []
    if "position_only_over_augmented" in ratios:
        r = ratios["position_only_over_augmented"]
        out.append({"claim": "a position-only policy is no worse in position (ratio position-only / augmented of "
                             "seed means, 95 % interval)", "paper": "yes (12.37 against 14.25 mm)",
                    "here": _ratio_here(r), "verdict": no_worse_verdict([r[k]["interval"] for k in SPEEDS]),
                    "why": f"position-only {_arm_mean(arms, 'position_only')}, augmented "
                           f"{_arm_mean(arms, 'augmented')}; three targets instead of six, with a penalty beta on the "
                           "motor speeds (not in the paper) holding the three free coordinates",
                    "where": "seeds.json; tdcr-lite seeds"})
    beyond = (("augmented_over_measured_ref", "(not in the paper) the perturbations against the unperturbed measured "
               "poses, N_p = 100", "measured_ref"),
              ("augmented_over_measured_ref_np250", "(not in the paper) the same at the paper's N_p = 250",
               "measured_ref_np250"),
              ("augmented_over_dataset_ref_np250", "(not in the paper) augmentation against Dataset Ref at the paper's "
               "N_p = 250", "non_augmented_np250"),
              ("augmented_over_dataset_ref_np250_np100_alpha", "(not in the paper) the same with the alphas tuned at "
               "N_p = 100", "non_augmented_np250_np100_alpha"))
    for name, claim, other in beyond:
        if name in ratios:
            r = ratios[name]
            numerator = seeds["comparisons"][name][0]
            out.append({"claim": claim + " (ratio of seed means, 95 % interval)", "paper": "-", "here": _ratio_here(r),
                        "verdict": BEYOND_VERDICT.get(v := seed_verdict([r[k]["interval"] for k in SPEEDS]), v),
                        "why": f"augmented {_arm_mean(arms, numerator)}, the other {_arm_mean(arms, other)}; failed "
                               f"holds {arms[numerator]['failed_holds']} of {arms[numerator]['runs']} and "
                               f"{arms[other]['failed_holds']} of {arms[other]['runs']} runs",
                        "where": "seeds.json; tdcr-lite seeds"})
    return out


def _seed_row(seeds: dict) -> dict:
    stats = seeds["statistics"]["letters"]
    ratio = stats["ratios"]["augmented_over_dataset_ref"]
    arms = stats["arms"]
    n = {arm: len(a["seeds"]) for arm, a in arms.items()}
    aug, ref = (arms[a]["position_mm"]["average"] for a in ("augmented", "non_augmented"))
    why = (f"over {n['augmented']} and {n['non_augmented']} training seeds: augmented {aug['mean']:.1f} mm "
           f"[{aug['interval'][0]:.1f}, {aug['interval'][1]:.1f}], Dataset Ref {ref['mean']:.1f} mm "
           f"[{ref['interval'][0]:.1f}, {ref['interval'][1]:.1f}] on average; failed holds (over "
           f"{stats['hold_failure_mm']:g} mm at the end of the hold) {arms['augmented']['failed_holds']} and "
           f"{arms['non_augmented']['failed_holds']} of {arms['augmented']['runs']} runs; seed 0 alone (Table I) "
           f"{aug['per_seed'][0] / ref['per_seed'][0]:.2f}")
    paper_n_p = stats["ratios"].get("augmented_over_dataset_ref_np250")
    if paper_n_p:
        why += (f"; at the paper's N_p = 250 the ratio is {paper_n_p['average']['point']:.2f} "
                f"[{paper_n_p['average']['interval'][0]:.2f}, {paper_n_p['average']['interval'][1]:.2f}] (a row below)")
    return {"claim": "augmentation cuts the position error against Dataset Ref, at the shipped N_p = 100 (ratio of "
                     "seed means per speed, 95 % interval)", "paper": "0.49 / 0.46 / 0.53 (N_p = 250)",
            "here": " / ".join(f"{ratio[k]['point']:.2f} [{ratio[k]['interval'][0]:.2f}, {ratio[k]['interval'][1]:.2f}]"
                               for k in SPEEDS),
            "verdict": seed_verdict([ratio[k]["interval"] for k in SPEEDS]), "why": why,
            "where": "seeds.json; tdcr-lite seeds"}


def claims(results: dict, oracle: dict | None = None, sweep: dict | None = None, seeds: dict | None = None) -> list[dict]:
    """Rows {claim, paper, here, verdict, why, where} from figures/results.json (with figures/oracle.json,
    figures/sweeps.json and figures/seeds.json, when given, for the rows that need them)."""
    checks = results["table1"]["checks"]
    out = []
    ratio = [checks[k]["position_ratio_to_non_augmented"] for k in SPEEDS]
    if seeds:
        out.append(_seed_row(seeds))
    else:
        out.append({"claim": "augmentation cuts the position error against Dataset Ref (ratio per speed, one seed)",
                    "paper": "0.49 / 0.46 / 0.53", "here": _per_speed(ratio),
                    "verdict": "at the shipped seed" if max(ratio) <= RATIO_HALVED else "not at every speed",
                    "why": _augmentation_why(results), "where": "table1.json, ablation.json; tdcr-lite reproduce"})
    ori = [checks[k]["orientation_ratio_to_non_augmented"] for k in SPEEDS]
    out.append({"claim": "... and the orientation error", "paper": "0.68 / 0.78 / 0.69", "here": _per_speed(ori),
                "verdict": "at the shipped seed" if max(ori) < 1 else "not at every speed",
                "why": "the same perturbations act on rx and ry; one training seed of each (the seed study measures "
                       "position only)", "where": "table1.json"})
    jac = [checks[k]["position_ratio_to_best_jacobian"] for k in SPEEDS]
    best = checks[SPEEDS[0]]["best_jacobian"]
    out.append({"claim": "the augmented policy beats the best Jacobian variant (position ratio)",
                "paper": "0.51 / 0.43 / 0.43 (against hybrid)", "here": _per_speed(jac),
                "verdict": "reproduced" if max(jac) <= 0.7 else ("at some speeds" if min(jac) < 1 else "not reproduced"),
                "why": _jacobian_why(results, oracle, best), "where": "table1.json, oracle.json"})
    below = [checks[k]["orientation_below_jacobian"] for k in SPEEDS]
    deg = lambda name: " / ".join(f"{_table_row(results, name, k, 'orientation_deg'):.1f}" for k in SPEEDS)  # noqa: E731
    out.append({"claim": "its orientation error is below the hybrid Jacobian's", "paper": "yes, 5-7 against 21-23 deg",
                "here": " / ".join(str(b) for b in below), "verdict": "reproduced" if all(below) else "not at every speed",
                "why": f"policy {deg('augmented')} deg, hybrid Jacobian {deg('jacobian_hybrid')} deg: the robot's "
                       "orientation errors are a few degrees for both, not the paper's 21-23", "where": "table1.json"})
    extra = _seed_ratio_rows(seeds) if seeds else []
    if extra and extra[0]["claim"].startswith("a position-only"):
        out.append(extra.pop(0))
    else:
        po = [checks[k]["position_only_not_worse"] for k in SPEEDS]
        out.append({"claim": "a position-only policy is no worse in position", "paper": "yes (12.37 against 14.25 mm)",
                    "here": " / ".join(str(b) for b in po), "verdict": "reproduced" if all(po) else "not at every speed",
                    "why": "three targets instead of six, with a penalty beta on the motor speeds (not in the paper, "
                           "chosen by tdcr-lite tune-policy --what motion) holding the three free coordinates",
                    "where": "table1.json"})
    n_r = results.get("fig4_n_r_mm")
    if n_r:
        falls = _falls(n_r)
        why = "single-seed sweep policies"
        if sweep and "n_r_curve_on_surrogate_mm" in sweep:
            on_sur = sweep["n_r_curve_on_surrogate_mm"]
            why = (f"with the surrogate as the plant (the paper's protocol) {_curve(on_sur)} mm, "
                   f"{'falling' if _falls(on_sur) else 'not falling'}; on the robot one policy per value, one seed")
        out.append({"claim": "Fig. 4: the error falls as N_r grows, flattening beyond 50", "paper": "yes",
                    "here": f"{_curve(n_r)} mm (N_r = {', '.join(sorted(n_r, key=float))})",
                    "verdict": "reproduced" if falls else "not on the robot", "why": why, "where": "sweeps.json"})
    np50 = results.get("np50_over_worst_np_ge150")
    if np50 is not None:
        out.append({"claim": "Fig. 5: N_p = 50 is far worse than N_p >= 150", "paper": "about 9 x",
                    "here": f"{np50:.2f} x", "verdict": "reproduced" if np50 >= 2 else "not reproduced",
                    "why": "a 1 s rollout sees little of what an action costs later: the robot's lag spreads it over "
                           "seconds (notebook 02)", "where": "sweeps.json"})
    fig3 = results.get("fig3") or {}
    if "pearson_r" in fig3:
        tracking = fig3.get("pearson_r_tracking")
        holds = fig3["pearson_r"] >= 0.8 and (tracking is None or tracking >= 0.8)
        here = f"r = {fig3['pearson_r']:.2f}"
        if tracking is not None:
            here += (f"; {tracking:.2f} without the policies that do not track ({fig3['n_diverged']} above "
                     f"{fig3['diverged_above_mm']:g} mm; Spearman {fig3['spearman_r_tracking']:.2f})")
        slope = fig3.get("surrogate_slope")
        b = fig3.get("surrogate_intercept_mm", 0.0)
        line = (f"surrogate = {slope:.2f} x robot {'+' if b >= 0 else '-'} {abs(b):.1f} mm (the paper's fit, about "
                "0.45 x)" if slope is not None else f"robot = {fig3['slope']:.2f} x surrogate")
        out.append({"claim": "Fig. 3: the surrogate ranks policies as the robot does", "paper": "strong linear relation",
                    "here": here, "verdict": "reproduced" if holds else
                    ("only with the diverging policy" if fig3["pearson_r"] >= 0.8 else "not reproduced"),
                    "why": line + ": " + ("the order holds among the policies that track" if holds else
                                          "one policy far from the rest makes r large by itself"),
                    "where": "sweeps.json"})
    out += extra
    if oracle:
        multiples = oracle["multiples_of_the_floor"]["augmented"]
        out.append({"claim": "(not in the paper) the augmented policy against the floor (oracle)", "paper": "-",
                    "here": _per_speed(multiples[k] for k in SPEEDS) + " x", "verdict": "measured",
                    "why": "the floor plans through exact copies of the robot; the gap is the surrogate's error and "
                           "the policy's training", "where": "oracle.json, tdcr-lite oracle"})
    return out


def markdown(rows: list[dict]) -> str:
    lines = ["| claim | the paper | here (23 / 38 / 58 mm/s) | verdict | why | where |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['here']} | {r['verdict']} | {r['why']} | {r['where']} |" for r in rows]
    return "\n".join(lines) + "\n"
