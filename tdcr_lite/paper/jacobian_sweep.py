"""The Jacobian baseline's sweep: its gain, damping and rotation weight, chosen on the robot on the tuning set.

Table I, the setpoint hold and the oracle use the sweep's choice (figures/jacobian_sweep.json, `tdcr-lite
jacobian-sweep`). The sweep runs on the tuning set (`tuning_paths`: the figure eight, a square and a triangle) at
each of the three speeds, never on a test path. It chooses one setting for all speeds and one per speed, each by
the policies' own eq. (9) pose cost and by the position error.
"""
from __future__ import annotations

from pathlib import Path

from .. import trajectories, tuning_paths
from ..evaluation import summarise, track_many
from ..jacobian import JacobianConfig, JacobianController
from ..robot import RobotParams

JACOBIAN_GAINS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 40.0)  # K, 1/s; below 0.5 lies K = 0, the feedforward-only row
JACOBIAN_DAMPINGS = (0.1, 0.3)  # relative damping of the least squares
JACOBIAN_ROTATION_WEIGHTS = (10.0, 30.0, 100.0, 300.0, 1000.0)  # w_R of eq. (4)'s W, mm/rad (the paper gives none)
JACOBIAN_CRITERION = "pose_cost"  # fixed before the sweep: the policies' own eq. (9) pose cost on the tuning path


def jacobian_config(row: dict) -> JacobianConfig:
    """The Jacobian configuration of a sweep row {mode, gain_per_s, damping, rotation_weight_mm_per_rad}."""
    return JacobianConfig(mode=row["mode"], gain_per_s=row["gain_per_s"], damping=row["damping"],
                          rotation_weight_mm_per_rad=row["rotation_weight_mm_per_rad"])


JACOBIAN_ROW_FIELDS = ("gain_per_s", "damping", "rotation_weight_mm_per_rad")


def read_sweep_best(path) -> dict:
    """The 'best' rows {mode: row} of a stored Jacobian sweep (figures/jacobian_sweep.json), checked: every row
    names its mode and holds finite numbers for JACOBIAN_ROW_FIELDS. ValueError naming the file and the field."""
    import json
    import math

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no Jacobian sweep found; run `tdcr-lite jacobian-sweep`")
    try:
        best = json.loads(path.read_text())["best"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: cannot read the Jacobian sweep's 'best' rows ({type(exc).__name__}); run "
                         "`tdcr-lite jacobian-sweep`") from None
    if not isinstance(best, dict) or not best:
        raise ValueError(f"{path}: 'best' is a {type(best).__name__}; expected {{mode: row}}")
    for mode, row in best.items():
        if not isinstance(row, dict) or row.get("mode") != mode:
            raise ValueError(f"{path}: best.{mode}: expected a row of mode {mode!r}")
        for field in JACOBIAN_ROW_FIELDS:
            value = row.get(field)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{path}: best.{mode}.{field} is {value!r}; expected a finite number")
    return best


def jacobian_for(mode: str, sweep_path, gain_per_s: float | None = None, damping: float | None = None) -> JacobianConfig:
    """The Jacobian baseline of `mode` at its swept best (the stored sweep at sweep_path, `read_sweep_best`), with a
    given gain (1/s) and/or damping in place of the swept ones; with both given no sweep is read, and the rotation
    weight is JacobianConfig's default."""
    given = {k: v for k, v in (("gain_per_s", gain_per_s), ("damping", damping)) if v is not None}
    if len(given) == 2:
        swept = {"rotation_weight_mm_per_rad": JacobianConfig.rotation_weight_mm_per_rad}
    else:
        best = read_sweep_best(sweep_path)
        if mode not in best:
            raise ValueError(f"{sweep_path}: no swept best for mode {mode!r} (has {sorted(best)})")
        swept = best[mode]
    return jacobian_config({**swept, "mode": mode, **given})


def sweep_jacobian(gains=JACOBIAN_GAINS, dampings=JACOBIAN_DAMPINGS, modes=("feedback", "hybrid"),
                   rotation_weights=JACOBIAN_ROTATION_WEIGHTS, params: RobotParams = RobotParams(),
                   paths=tuning_paths.TUNING_SET, speeds=trajectories.SPEEDS_MM_S, make_reference=None) -> dict:
    """The documented sweep of the Jacobian baseline's gain, damping and rotation weight on the tuning set
    (`tuning_paths`: paths, default all of it) at each of the speeds (mm/s), like the policies' tuning; every
    setting of one speed in one batch. make_reference(path name, speed) -> Reference: another robot's
    references for those paths (default `tuning_paths.reference` on params).

    Returns {'rows': [{mode, gain_per_s, damping, rotation_weight_mm_per_rad, speed_mm_s, position_mm,
    orientation_deg, smoothness_mm_s, pose_cost}]: each setting's step-weighted errors over the paths at each speed,
    and over every run with speed_mm_s 'average'; 'best': {mode: the 'average' row with the lowest
    JACOBIAN_CRITERION}: one setting for every speed; 'best_position': {mode: the 'average' row with the lowest
    position error}; 'best_per_speed' and 'best_position_per_speed': {speed: the row of that speed with the lowest
    criterion / position error over every mode}: a setting per speed (`SpeedScheduledJacobian`);
    'rotation_weight_sensitivity': {mode: the 'average' rows at the best row's gain and damping, one per rotation
    weight}} (feedforward-only has no gain)."""
    all_modes = ("feedforward",) + tuple(modes)
    configs = [JacobianConfig(mode=mode, gain_per_s=gain, damping=damping, rotation_weight_mm_per_rad=w)
               for mode in all_modes
               for gain in ((0.0,) if mode == "feedforward" else gains) for damping in dampings for w in rotation_weights]
    runs = {c: [] for c in configs}
    for speed in speeds:
        refs = [make_reference(name, speed) if make_reference else tuning_paths.reference(name, speed, params)
                for name in paths]
        batch = track_many(JacobianController([c for c in configs for _ in refs], params),
                           [r for _ in configs for r in refs], params)
        for k, c in enumerate(configs):
            runs[c] += batch[k * len(refs):(k + 1) * len(refs)]
    rows = []
    for c in configs:
        for speed, summary in summarise(runs[c]).items():
            rows.append({"mode": c.mode, "gain_per_s": c.gain_per_s, "damping": c.damping,
                         "rotation_weight_mm_per_rad": c.rotation_weight_mm_per_rad, "speed_mm_s": speed,
                         **{f: summary[f] for f in ("position_mm", "orientation_deg", "smoothness_mm_s", "pose_cost")}})
    average = [r for r in rows if r["speed_mm_s"] == "average"]

    def lowest(candidates, field):
        return min(candidates, key=lambda r: r[field])

    best = {m: lowest([r for r in average if r["mode"] == m], JACOBIAN_CRITERION) for m in all_modes}
    best_position = {m: lowest([r for r in average if r["mode"] == m], "position_mm") for m in all_modes}
    per_speed = {str(float(v)): [r for r in rows if r["speed_mm_s"] == float(v)] for v in speeds}
    sensitivity = {m: [r for r in average if r["mode"] == m and r["gain_per_s"] == b["gain_per_s"]
                       and r["damping"] == b["damping"]] for m, b in best.items()}
    return {"rows": rows, "best": best, "best_position": best_position, "criterion": JACOBIAN_CRITERION,
            "best_per_speed": {v: lowest(rs, JACOBIAN_CRITERION) for v, rs in per_speed.items()},
            "best_position_per_speed": {v: lowest(rs, "position_mm") for v, rs in per_speed.items()},
            "rotation_weight_sensitivity": sensitivity,
            "tuning": {"paths": list(paths), "speeds_mm_s": [float(v) for v in speeds]}}


def per_speed_configs(rows_by_speed: dict) -> dict:
    """{speed mm/s: JacobianConfig} from a sweep's 'best_per_speed' or 'best_position_per_speed' rows."""
    return {float(v): jacobian_config(row) for v, row in rows_by_speed.items()}
