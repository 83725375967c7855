"""The claims table (studies/claims.py): the verdict rule on hand-made intervals, the rows on made-up stored files,
and the shipped table against figures/ and the three places that show it."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from studies import claims, seeds
from tdcr_lite.paper import doc_tables
from tests.test_seeds import fake_runs

ROOT = Path(__file__).resolve().parents[1]
FIG = ROOT / "figures"
Y, P, N, U = claims.YES, claims.PARTLY, claims.NO, claims.NOT_RESOLVED


@pytest.mark.parametrize("interval, side, paper, expected", [
    ((0.3, 0.6), "below", 0.5, Y),     # below 1, holds the paper's 0.5
    ((0.2, 0.4), "below", 0.5, Y),     # below 1, beyond the paper's value: stronger
    ((0.6, 0.9), "below", 0.5, P),     # below 1, wholly short of 0.5
    ((0.6, 0.9), "below", None, Y),    # no paper value: the side decides
    ((0.8, 1.2), "below", 0.5, U),     # holds 1
    ((1.1, 1.4), "below", 0.5, N),     # the other side
    ((1.1, 1.4), "above", 1.5, P),     # growth, smaller than the paper's
    ((1.4, 1.7), "above", 1.5, Y),
    ((0.7, 0.9), "above", 1.5, N),
])
def test_the_verdict_follows_where_the_interval_lies(interval, side, paper, expected):
    assert claims.verdict(interval, 1.0, side, paper) == expected


def test_the_verdict_refuses_a_reversed_interval_or_an_unknown_side():
    with pytest.raises(ValueError, match="lo <= hi"):
        claims.verdict((0.9, 0.2), 1.0, "below")
    with pytest.raises(ValueError, match="side"):
        claims.verdict((0.2, 0.9), 1.0, "under")


@pytest.mark.parametrize("per_speed, expected", [((Y, Y, Y), Y), ((Y, P, U), P), ((N, N, Y), P), ((U, N, U), U),
                                                 ((N, N, N), N), ((U, U, U), U), ((P, P, P), P)])
def test_a_row_combines_its_speeds(per_speed, expected):
    assert claims.combined(per_speed) == expected


def test_the_fisher_interval_holds_r_and_narrows_with_more_pairs():
    lo, hi = claims.fisher_interval(0.85, 12)
    assert lo < 0.85 < hi and (round(lo, 2), round(hi, 2)) == (0.54, 0.96)  # tanh(atanh(r) -+ 1.96 / 3)
    lo2, hi2 = claims.fisher_interval(0.85, 100)
    assert lo < lo2 < 0.85 < hi2 < hi
    with pytest.raises(ValueError, match="at least 4"):
        claims.fisher_interval(0.9, 3)


def test_the_speed_ratio_is_the_ratio_of_seed_means_with_its_interval():
    per_seed = {"23.0": [10.0, 12.0, 11.0, 9.0], "58.0": [15.0, 18.0, 16.0, 14.0]}
    r = claims.speed_ratio(per_seed, "test")
    assert r["point"] == pytest.approx(63 / 42)
    assert r["interval"][0] < r["point"] < r["interval"][1]
    assert claims.speed_ratio(per_seed, "test") == r  # seeded by its name


def test_the_orientation_ratio_reads_each_runs_orientation():
    num = {s: [dict(r, orientation_deg=2.0) for r in fake_runs(10.0, 1.0, s)] for s in range(4)}
    den = {s: [dict(r, orientation_deg=4.0) for r in fake_runs(20.0, 1.0, 10 + s)] for s in range(4)}
    rng = np.random.default_rng(0)
    r = seeds.ratio_statistics(num, den, rng, field="orientation_deg")
    assert all(v["point"] == pytest.approx(0.5) and v["interval"] == pytest.approx([0.5, 0.5]) for v in r.values())
    assert seeds.ratio_statistics(num, den, np.random.default_rng(0))["average"]["point"] == pytest.approx(0.5, abs=0.05)


LEVELS = {"augmented": 9.0, "non_augmented": 20.0, "augmented_np250": 8.5, "non_augmented_np250": 9.0,
          "position_only": 6.0, "commanded_augmented": 9.03, "commanded_augmented_np250": 8.52}  # mm


def fake_figures(tmp_path, r_tracking=0.9, n_policies=13) -> Path:
    """A figures folder with made-up seeds.json, table1.json and sweeps.json of the shapes their commands write."""
    evaluated = {arm: {s: fake_runs(level, 0.3, 10 * k + s) for s in range(5)}
                 for k, (arm, level) in enumerate(LEVELS.items())}
    report = {"statistics": {"letters": seeds.statistics(evaluated)},
              "comparisons": {k: list(v) for k, v in seeds.COMPARISONS.items()},
              "policies": {f"{arm} seed {s}": {"runs": {"letters": runs}}
                           for arm, by_seed in evaluated.items() for s, runs in by_seed.items()}}
    speeds = ("23.0", "38.0", "58.0", "average")
    rows = {"jacobian_hybrid": {k: {"position_mm": v} for k, v in zip(speeds, (5.0, 8.0, 27.0, 11.0))}}
    table = {"rows": rows, "checks": {k: {"best_jacobian": "jacobian_hybrid"} for k in speeds[:3]}}
    sweeps = {"n_p_curve_mm": {"50": 60.0, "100": 12.0, "150": 13.0}, "paper_fig5_mm": {"50": 124.94},
              "np50_over_worst_np_ge150": 4.6, "n_r_curve_mm": {"1": 20.0, "50": 12.0},
              "fig3": {"n_policies": n_policies, "n_diverged": 1, "pearson_r_tracking": r_tracking}}
    for name, tree in (("seeds.json", report), ("table1.json", table), ("sweeps.json", sweeps)):
        (tmp_path / name).write_text(json.dumps(tree))
    return tmp_path


def test_each_row_s_verdict_follows_its_made_up_interval(tmp_path):
    rows = {r["claim"].split(" (")[0]: r for r in claims.claims(fake_figures(tmp_path))}
    head = rows["Augmentation lowers the position error"]
    assert head["shipped"]["verdict"] == Y  # 9 against 20: 0.45, beyond the paper's 0.46-0.53
    assert head["paper_np"]["verdict"] == P  # 8.5 against 9: below 1, far short of the paper's
    assert rows["The error falls as N_r grows, flattening beyond 50"]["shipped"]["verdict"] == claims.ONE_SEED
    jac = rows["The policy beats the Jacobian controller in position"]["shipped"]
    assert [jac["verdicts"][k] for k in ("23.0", "38.0", "58.0")] == [N, N, Y] and jac["verdict"] == P
    base = rows["Perturbing the measured poses beats perturbing the commanded references"]
    assert base["shipped"]["verdict"] == U  # 9.03 against 9 with a 0.3 mm spread
    fig3 = rows["The surrogate's errors correlate strongly with the robot's"]["shipped"]
    assert fig3["verdict"] == U  # 0.9 over 12 policies: [0.69, 0.97] holds 0.7
    strong = claims.claims(fake_figures(tmp_path, r_tracking=0.9, n_policies=40))
    assert next(r for r in strong if r["claim"].startswith("The surrogate"))["shipped"]["verdict"] == Y


def test_the_table_shows_every_row_with_its_verdict_and_command(tmp_path):
    rows = claims.claims(fake_figures(tmp_path))
    lines = claims.markdown_table(rows)
    assert len(lines) == len(rows) + 2 and all(line.count("|") == 8 for line in lines)
    assert all(f"`{r['command']}`" in line and claims.verdict_cell(r) in line for r, line in zip(rows, lines[2:]))
    claims.stage(tmp_path)
    assert (tmp_path / "claims.md").read_text() == claims.markdown(rows)
    assert json.loads((tmp_path / "claims.json").read_text())["rule"] == list(claims.RULE)


def test_the_stored_claims_are_those_the_stored_files_give():
    """figures/claims.md and claims.json are `tdcr-lite claims`'s output for figures/ as it is: a stored number that
    moved without the table fails here."""
    rows = claims.claims(FIG)
    assert (FIG / "claims.md").read_text() == claims.markdown(rows), "figures/claims.md is stale: tdcr-lite claims"
    stored = json.loads((FIG / "claims.json").read_text())
    assert [claims.verdict_cell(r) for r in stored["rows"]] == [claims.verdict_cell(r) for r in rows]
    assert len(rows) == 10 and all(r["command"] and r["file"] and r["time"] for r in rows)


def _table_after_marker(text: str, name: str) -> list:
    lines = text.splitlines()
    k = lines.index(f"<!-- table: {name} -->") + 1
    out = []
    while k < len(lines) and lines[k].startswith("|"):
        out.append(lines[k])
        k += 1
    return out


def test_readme_docs_and_notebook_05_show_the_same_table_and_rule():
    table = claims.markdown_table(claims.claims(FIG))
    assert doc_tables.claims() == table
    for doc in ("README.md", "docs/results.md"):
        text = (ROOT / doc).read_text()
        assert _table_after_marker(text, "claims") == table, f"{doc}: the claims table differs (tdcr-lite claims)"
        assert all(line in text for line in claims.RULE), f"{doc}: the verdict rule is not printed under the table"
    readme = (ROOT / "README.md").read_text()
    assert readme.index("<!-- table: claims -->") < readme.index("<!-- table: table1 -->")
    notebook = json.loads((ROOT / "notebooks" / "05_reproduce_the_paper.ipynb").read_text())
    shown = [c for c in notebook["cells"] if c["cell_type"] == "code" and "claims.md" in "".join(c["source"])]
    assert shown, "notebook 05 shows no figures/claims.md"
    outputs = ["".join(o.get("data", {}).get("text/markdown", "")) for c in shown for o in c.get("outputs", [])]
    assert any(all(line in out for line in table) for out in outputs)


def test_a_verdict_is_a_yes_only_where_every_speed_gives_it():
    rows = claims.claims(FIG)
    for r in rows:
        for m in (r["paper_np"], r["shipped"]):
            if m is not None and m["verdicts"]:
                assert m["verdict"] == claims.combined(m["verdicts"].values())
                assert (m["verdict"] == Y) == all(v == Y for v in m["verdicts"].values())


OWN_VERDICTS = re.compile(r"\b(reproduced|reproduces|met|confirmed|halved)\b", re.I)  # verdicts of no rule


def _notebook_markdown(name: str) -> list:
    cells = json.loads((ROOT / "notebooks" / name).read_text())["cells"]
    return [" ".join("".join(c["source"]).split()) for c in cells if c["cell_type"] == "markdown"]


def test_no_prose_gives_a_verdict_of_its_own():
    """README's Results, docs/results.md and notebook 05 say whether a claim holds only in the rule's words: no
    "reproduced" or "met" of their own beside the table."""
    texts = {"README.md": (ROOT / "README.md").read_text().split("## Results")[1].split("\n## ")[0],
             "docs/results.md": (ROOT / "docs" / "results.md").read_text(),
             "notebooks/05": "\n".join(_notebook_markdown("05_reproduce_the_paper.ipynb"))}
    found = {doc: sorted(set(OWN_VERDICTS.findall(text))) for doc, text in texts.items()}
    assert not any(found.values()), f"verdict words beside the claims table: {found}"


def test_notebook_05_s_summary_states_the_table_s_verdicts():
    rows = json.loads((FIG / "claims.json").read_text())["rows"]

    def v(start, key="paper_np"):
        return next(r for r in rows if r["claim"].startswith(start))[key]["verdict"]

    assert v("Augmentation lowers the orientation error") == v("Augmentation lowers the orientation error", "shipped")
    summary = next(t for t in _notebook_markdown("05_reproduce_the_paper.ipynb") if t.startswith("## Summary"))
    said = [f"Augmentation lowers the position error at the paper's N_p = 250 "
            f"({v('Augmentation lowers the position error')}: not resolved at 58 mm/s)",
            f"at the shipped N_p = 100 ({v('Augmentation lowers the position error', 'shipped')})",
            f"It lowers the orientation error at both ({v('Augmentation lowers the orientation error')})",
            f"The policy against the best Jacobian variant: {v('The policy beats')}.",
            f"Fig. 3's correlation is {v('The surrogate', 'shipped')} from \"strong\""]
    assert [s for s in said if s not in summary] == []


def test_notebook_05_opens_with_the_table_s_verdicts():
    rows = json.loads((FIG / "claims.json").read_text())["rows"]

    def v(start, key="paper_np"):
        return next(r for r in rows if r["claim"].startswith(start))[key]["verdict"]

    opening = next(t for t in _notebook_markdown("05_reproduce_the_paper.ipynb")
                   if t.startswith("**The verdict in five lines**"))
    said = [f"the position error: {v('Augmentation lowers the position error')} at the paper's N_p = 250 (not resolved "
            f"at 58 mm/s), {v('Augmentation lowers the position error', 'shipped')} at the shipped N_p = 100",
            f"the orientation error: {v('Augmentation lowers the orientation error')} at both",
            f"the best Jacobian variant: {v('The policy beats')}.",
            f"A longer N_p helps: {v('A longer N_p')}.",
            f"more precise in position: {v('A position-only', 'shipped')}.",
            f"Fig. 3's strong correlation: {v('The surrogate', 'shipped')}.",
            f"Fig. 4 and Fig. 5: {v('The error falls as N_r', 'shipped')} per point"]
    assert [s for s in said if s not in opening] == []
