"""The paper's claims against this reproduction, one row each, computed from the main job's files (never typed in):
claim | the paper | here | verdict | where it is measured."""
from __future__ import annotations

SPEEDS = ("23.0", "38.0", "58.0")


def _per_speed(values) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


def claims(results: dict, oracle: dict | None = None) -> list[dict]:
    """Rows {claim, paper, here, verdict, where} from figures/results.json (and figures/oracle.json if given)."""
    rows_t, checks = results["table1"]["rows"], results["table1"]["checks"]
    out = []
    ratio = [checks[k]["position_ratio_to_non_augmented"] for k in SPEEDS]
    out.append({"claim": "augmentation cuts the position error against Dataset Ref (ratio per speed)",
                "paper": "0.49 / 0.46 / 0.53", "here": _per_speed(ratio),
                "verdict": "reproduced" if max(ratio) <= 0.7 else "not at every speed",
                "where": "table1.json, tdcr-lite reproduce"})
    ori = [checks[k]["orientation_ratio_to_non_augmented"] for k in SPEEDS]
    out.append({"claim": "... and the orientation error", "paper": "0.68 / 0.78 / 0.69", "here": _per_speed(ori),
                "verdict": "reproduced" if max(ori) < 1 else "not at every speed", "where": "table1.json"})
    jac = [checks[k]["position_ratio_to_best_jacobian"] for k in SPEEDS]
    out.append({"claim": "the augmented policy beats the best Jacobian variant (position ratio)",
                "paper": "0.51 / 0.43 / 0.43 (against hybrid)", "here": _per_speed(jac),
                "verdict": "reproduced" if max(jac) <= 0.7 else ("at some speeds" if min(jac) < 1 else "not reproduced"),
                "where": "table1.json"})
    below = [checks[k]["orientation_below_jacobian"] for k in SPEEDS]
    out.append({"claim": "its orientation error is below the hybrid Jacobian's", "paper": "yes, 5-7 against 21-23 deg",
                "here": " / ".join(str(b) for b in below), "verdict": "reproduced" if all(below) else "not at every speed",
                "where": "table1.json"})
    po = [checks[k]["position_only_not_worse"] for k in SPEEDS]
    out.append({"claim": "a position-only policy is no worse in position", "paper": "yes (12.37 against 14.25 mm)",
                "here": " / ".join(str(b) for b in po), "verdict": "reproduced" if all(po) else "not at every speed",
                "where": "table1.json"})
    np50 = results.get("np50_over_worst_np_ge150")
    if np50 is not None:
        out.append({"claim": "Fig. 5: N_p = 50 is far worse than N_p >= 150", "paper": "about 9 x",
                    "here": f"{np50:.2f} x", "verdict": "reproduced" if np50 >= 2 else "not reproduced",
                    "where": "sweeps.json"})
    fig3 = results.get("fig3") or {}
    if "pearson_r" in fig3:
        out.append({"claim": "Fig. 3: the surrogate ranks policies as the robot does", "paper": "strong linear relation",
                    "here": f"r = {fig3['pearson_r']:.2f}", "verdict": "reproduced" if fig3["pearson_r"] >= 0.8
                    else "not reproduced", "where": "sweeps.json"})
    if oracle:
        multiples = oracle["multiples_of_the_floor"]["augmented"]
        out.append({"claim": "(not in the paper) the augmented policy against the floor (oracle)", "paper": "-",
                    "here": _per_speed(multiples[k] for k in SPEEDS) + " x", "verdict": "measured",
                    "where": "oracle.json, tdcr-lite oracle"})
    return out


def markdown(rows: list[dict]) -> str:
    lines = ["| claim | the paper | here (23 / 38 / 58 mm/s) | verdict | where |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['here']} | {r['verdict']} | {r['where']} |" for r in rows]
    return "\n".join(lines) + "\n"
