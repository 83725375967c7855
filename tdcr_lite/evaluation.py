"""Closed-loop evaluation on the synthetic robot (never on the surrogate) and the authors' metrics.

Protocol per trajectory: pre-position (a 3 s minimum-jerk motor move to the nominal IK of the first reference
point), settle with the controller holding the first reference point, then track. Errors are measured on the
robot's noise-free, latency-free pose:

- position error: mean over steps of |p_{t+1} - p*_t| (mm): the reference logged at step t is the target of the
  observation at t + 1;
- orientation error: mean geodesic angle arccos((tr(R^T R*) - 1)/2) (deg);
- smoothness: mean |a_t - a_{t-1}| (mm/s per step), which makes oscillation visible.
Averages over trajectories are weighted by step count.

Batched: `track_many` runs one controller on several references as one batch of robot sessions (one Python loop
for all of them); each run gets exactly the physics, noise and latency it gets alone (`track`, the batch of one).
In float64 the two agree to rounding (1e-13 mm); a float32 policy's matrix products round differently in a batch
than in a batch of one, which moves its errors by up to about 1e-3 mm.

Self-excited oscillation (`setpoint_hold`): after a step of the setpoint (`trajectories.setpoint_step`) the
reference stands still; over the last tail_s seconds, the tip's peak-to-peak excursion (largest over x, y, z, mm)
and its rms speed (mm/s) measure how much the controller keeps it moving by itself.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .collect import follow_motor_path, minimum_jerk
from .prediction import pose_errors
from .robot import POSE_SLICE, RobotParams, SyntheticTDCR
from .trajectories import Reference

EVAL_SEED = 2000  # the evaluation sessions' seed: physics never seen in the dataset (seed 0)
HOLD_TAIL_S = 4.0  # s: the end of a setpoint hold that is measured, well after the step has settled
HOLD_SETTLE_S = 5.0  # s: settle on the first setpoint before the run, longer than for a letter so the step starts at rest


@dataclass
class TrackingResult:
    name: str
    speed_mm_s: float
    steps: int
    position_mm: float
    orientation_deg: float
    smoothness_mm_s: float
    tip_mm: np.ndarray  # (T, 3) noise-free tip during tracking
    actions: np.ndarray  # (T, 9)


def _per_run(value, n: int, name: str) -> list:
    """One int for every run, or one per run."""
    values = [int(value)] * n if np.ndim(value) == 0 else [int(v) for v in np.asarray(value).reshape(-1)]
    if len(values) != n:
        raise ValueError(f"{name}: expected one int or one per reference ({n}), got {len(values)}")
    return values


def _padded(references: list) -> tuple[torch.Tensor, list]:
    """References (B, T_max, 6), each padded with its own last pose (what a look-ahead past the end sees anyway),
    and their lengths T_b."""
    if not references:
        raise ValueError("references: need at least one reference")
    lengths = [len(r.poses) for r in references]
    if min(lengths) < 2:
        raise ValueError(f"references: each needs at least 2 poses, got lengths {lengths}")
    t_max = max(lengths)
    ref = torch.stack([torch.as_tensor(np.concatenate([r.poses, np.repeat(r.poses[-1:], t_max - len(r.poses), 0)]),
                                       dtype=torch.float64) for r in references])
    return ref, lengths


def _settled(controller, references: list, params: RobotParams, session_ids: list, seeds: list, settle_s: float,
             on_step=None):
    """Pre-position one fresh robot session per reference and settle the controller on each first point.

    Robot b is session session_ids[b] with seed seeds[b] and its own noise stream: exactly the robot it would be
    alone. on_step(obs, action), if given, sees every settle step's (o_t, a_t) pairs (B, 24), (B, 9).
    Returns (robot, o_t (B, 24), padded references (B, T_max, 6), lengths)."""
    ref, lengths = _padded(references)
    robot = SyntheticTDCR(params, session_ids, seeds)
    config0 = torch.as_tensor(np.stack([r.config[0] for r in references]), dtype=torch.float64)
    l_start = robot.nominal.motors(config0).numpy()  # (B, 9)
    n_move = int(round(3.0 / params.dt_s))
    path = np.stack([np.concatenate([np.zeros((1, 9)), minimum_jerk(np.zeros(9), l, n_move)]) for l in l_start])
    follow_motor_path(robot, path)
    obs = robot.last_observation
    controller.reset()
    hold = ref[:, :1].expand(ref.shape)  # settle on the first point
    for _ in range(int(round(settle_s / params.dt_s))):
        a = controller.act(obs, hold, 0)
        if on_step is not None:
            on_step(obs, a)
        obs = robot.step(a)
    return robot, obs, ref, lengths


def _result(reference: Reference, ref: torch.Tensor, poses: torch.Tensor, actions: torch.Tensor) -> TrackingResult:
    pos, rot = pose_errors(poses, ref[:-1])
    smooth = (actions[1:] - actions[:-1]).norm(dim=-1).mean().item()
    return TrackingResult(reference.name, reference.speed_mm_s, len(poses), pos.mean().item(), rot.mean().item(),
                          smooth, poses[:, :3].numpy(), actions.numpy())


def _results(references: list, ref: torch.Tensor, lengths: list, poses: torch.Tensor, actions: torch.Tensor) -> list:
    """Per-run results from the batch's poses (B, T_max - 1, 6) and actions (B, T_max - 1, 9), each run cut to its
    own T_b - 1 tracking steps."""
    return [_result(r, ref[b, :n], poses[b, :n - 1], actions[b, :n - 1])
            for b, (r, n) in enumerate(zip(references, lengths))]


def _active(lengths: list, t: int) -> int:
    """How many leading runs of the batch are still tracking at step t: the last one whose reference goes on."""
    return 1 + max(b for b, n in enumerate(lengths) if n - 1 > t)


def _closed_loop(controller, plant_step, obs, ref: torch.Tensor, lengths: list, drop) -> tuple:
    """The tracking loop shared by the robot and the surrogate as plant: act, step, record; when the last runs of
    the batch have ended they are dropped (drop(n) keeps the first n), if the controller can follow
    (`keep_first`). plant_step(a) -> (next obs, pose (n, 6)). Returns poses (B, T_max - 1, 6), actions."""
    batch, n_steps = ref.shape[0], ref.shape[1] - 1
    poses, actions = torch.zeros(batch, n_steps, 6, dtype=torch.float64), None
    shrink = hasattr(controller, "keep_first")
    n = batch
    for t in range(n_steps):
        if shrink and _active(lengths, t) < n:
            n = _active(lengths, t)
            controller.keep_first(n)
            obs = drop(n, obs)
        a = controller.act(obs, ref[:n], t)
        obs, pose = plant_step(a)
        if actions is None:
            actions = torch.zeros(batch, n_steps, a.shape[-1], dtype=a.dtype)  # the controller's own dtype
        poses[:n, t], actions[:n, t] = pose.double(), a
    return poses, actions


def track_many(controller, references: list, params: RobotParams = RobotParams(), session_id=0, seed=EVAL_SEED,
               settle_s: float = 2.0) -> list:
    """Run a controller along several references at once, one fresh robot session each: [TrackingResult].

    The runs are one batch (B = len(references)) stepped together; run b sees exactly the physics, noise and
    latency it sees alone (`track`), on session session_id (int, or one per reference) with seed seed (int, or
    one per reference). References of different lengths are padded with their last pose; each run is measured
    over its own steps. The controller has reset() and act(obs (B, 24), reference (B, T, 6), t) -> action (B, 9)
    mm/s, where t is the index of the reference point the next observation should reach; it may look ahead in
    `reference`. With keep_first(n) (keep the first n rows of its batch) it also lets the runs at the end of the
    batch that have ended drop out. A controller that holds one configuration per run (a JacobianController over
    a sweep) must have them in the order of `references`."""
    n = len(references)
    robot, obs, ref, lengths = _settled(controller, references, params, _per_run(session_id, n, "session_id"),
                                        _per_run(seed, n, "seed"), settle_s)

    def plant_step(a):
        return robot.step(a), robot.true_pose()

    def drop(k, o):
        robot.keep_first(k)
        return o[:k]

    return _results(references, ref, lengths, *_closed_loop(controller, plant_step, obs, ref, lengths, drop))


def track(controller, reference: Reference, params: RobotParams = RobotParams(), session_id: int = 0,
          seed: int = EVAL_SEED, settle_s: float = 2.0) -> TrackingResult:
    """Run a controller along one reference on a fresh robot session: `track_many` with a batch of one."""
    return track_many(controller, [reference], params, session_id, seed, settle_s)[0]


@torch.no_grad()
def track_many_on_surrogate(controller, references: list, surrogate, params: RobotParams = RobotParams(),
                            session_id=0, seed: int = EVAL_SEED, settle_s: float = 2.0) -> list:
    """The same runs with the learned surrogate as the plant: what the model *predicts* the errors would be.

    The robots are pre-positioned and settled exactly as in `track_many` while the surrogate filters the real
    (o, a) pairs; from the first tracking step on, the surrogate's own predictions are the observations (eq. 1)
    and the error is measured on its predicted pose. Only for comparing model-measured with robot-measured errors
    (Fig. 3): a controller is judged on the robot, with `track_many`."""
    n, dtype = len(references), surrogate.obs_mean.dtype
    h = [surrogate.initial_state(n)]

    def feed(o, a):
        h[0] = surrogate.core(h[0], o.to(dtype), a.to(dtype))

    _, obs, ref, lengths = _settled(controller, references, params, _per_run(session_id, n, "session_id"),
                                    _per_run(seed, n, "seed"), settle_s, on_step=feed)
    state = {"h": h[0], "obs": obs.to(dtype)}

    def plant_step(a):
        state["h"], state["obs"] = surrogate.step(state["h"], state["obs"], a.to(dtype))
        return state["obs"], state["obs"][:, POSE_SLICE]

    def drop(k, o):
        state["h"], state["obs"] = state["h"][:k], state["obs"][:k]
        return o[:k]

    poses, actions = _closed_loop(controller, plant_step, state["obs"], ref, lengths, drop)
    return _results(references, ref, lengths, poses, actions.double())


def track_on_surrogate(controller, reference: Reference, surrogate, params: RobotParams = RobotParams(),
                       session_id: int = 0, seed: int = EVAL_SEED, settle_s: float = 2.0) -> TrackingResult:
    """`track_many_on_surrogate` with a batch of one."""
    return track_many_on_surrogate(controller, [reference], surrogate, params, session_id, seed, settle_s)[0]


def summarise(results: list) -> dict:
    """Step-weighted averages per speed and overall: {speed or 'average': {'position_mm', 'orientation_deg'}}."""
    out = {}
    groups = {}
    for r in results:
        groups.setdefault(r.speed_mm_s, []).append(r)
    groups["average"] = results
    for key, rs in groups.items():
        w = np.array([r.steps for r in rs], dtype=float)
        out[key] = {"position_mm": float(np.average([r.position_mm for r in rs], weights=w)),
                    "orientation_deg": float(np.average([r.orientation_deg for r in rs], weights=w)),
                    "smoothness_mm_s": float(np.average([r.smoothness_mm_s for r in rs], weights=w))}
    return out


TUNING = ("figure8", 38.0)  # the tuning trajectory of the baseline: not one of the test letters


def sweep_jacobian(gains=(1.0, 2.0, 3.0, 5.0, 10.0, 20.0), dampings=(0.1, 0.3), modes=("feedback", "hybrid"),
                   params: RobotParams = RobotParams(), ik_model: str = "nominal") -> dict:
    """The documented gain and damping sweep of the Jacobian baseline on the tuning trajectory (its orientation
    from the IK of ik_model, see trajectories).

    Returns {'rows': [{mode, gain_per_s, damping, position_mm, orientation_deg, smoothness_mm_s}],
    'best': {mode: the row with the lowest position error}} (feedforward-only has no gain: one row)."""
    from .jacobian import JacobianConfig, JacobianController
    from .trajectories import letter

    ref = letter(*TUNING, params, ik_model)
    configs = [JacobianConfig(mode=mode, gain_per_s=gain, damping=damping) for mode in ("feedforward",) + tuple(modes)
               for gain in ((0.0,) if mode == "feedforward" else gains) for damping in dampings]
    runs = track_many(JacobianController(configs, params), [ref] * len(configs), params)  # the sweep in one batch
    rows = [{"mode": c.mode, "gain_per_s": c.gain_per_s, "damping": c.damping, "position_mm": r.position_mm,
             "orientation_deg": r.orientation_deg, "smoothness_mm_s": r.smoothness_mm_s} for c, r in zip(configs, runs)]
    best = {m: min((r for r in rows if r["mode"] == m), key=lambda r: r["position_mm"]) for m in ("feedforward",) + tuple(modes)}
    return {"rows": rows, "best": best, "tuning": {"trajectory": TUNING[0], "speed_mm_s": TUNING[1]}}


def evaluate_all(controller, references: list, params: RobotParams = RobotParams()) -> tuple[list, dict]:
    """Track every reference (e.g. the 15 trajectory-speed pairs of Table I); results and their summary."""
    results = track_many(controller, references, params)
    return results, summarise(results)


HOLD_TRACES = ("time_s", "tip_mm")  # the per-step arrays of a setpoint_hold result; the rest are its numbers


def setpoint_holds(controller, reference: Reference, runs: int = 1, params: RobotParams = RobotParams(),
                   tail_s: float = HOLD_TAIL_S, settle_s: float = HOLD_SETTLE_S, session_id=0,
                   seed=EVAL_SEED) -> list:
    """`setpoint_hold` for `runs` copies of the reference in one batch (`track_many`): one result per run, e.g.
    for a JacobianController holding one configuration per run, or one session id per run."""
    n_tail = int(round(tail_s / params.dt_s))
    target = np.asarray(reference.poses[1:, :3])
    if n_tail < 2 or n_tail >= len(target) or np.ptp(target[-n_tail:], axis=0).max() > 0:
        raise ValueError(f"setpoint_hold: the reference {reference.name!r} must stand still over the last "
                         f"tail_s = {tail_s} s of its {len(target) * params.dt_s:.1f} s")
    out = []
    for r in track_many(controller, [reference] * runs, params, session_id, seed, settle_s):
        tail = r.tip_mm[-n_tail:]
        speed = np.linalg.norm(np.diff(tail, axis=0), axis=1) / params.dt_s
        out.append({"tail_peak_to_peak_mm": float(np.ptp(tail, axis=0).max()),
                    "tail_speed_rms_mm_s": float(np.sqrt(np.mean(speed ** 2))),
                    "tail_error_mm": float(np.linalg.norm(tail - target[-n_tail:], axis=1).mean()),
                    "orientation_deg": r.orientation_deg,
                    "time_s": np.arange(1, len(r.tip_mm) + 1) * params.dt_s, "tip_mm": r.tip_mm})
    return out


def setpoint_hold(controller, reference: Reference, params: RobotParams = RobotParams(), tail_s: float = HOLD_TAIL_S,
                  settle_s: float = HOLD_SETTLE_S, session_id: int = 0, seed: int = EVAL_SEED) -> dict:
    """Track a setpoint step (`trajectories.setpoint_step`) on the robot after settle_s (s) on its first point;
    measure the last tail_s seconds, where the reference stands still. Returns {'tail_peak_to_peak_mm',
    'tail_speed_rms_mm_s', 'tail_error_mm' (mean distance to the setpoint, mm), 'orientation_deg' (whole run),
    'time_s' (T,), 'tip_mm' (T, 3)}."""
    return setpoint_holds(controller, reference, 1, params, tail_s, settle_s, session_id, seed)[0]


def oscillation_sweep(gains=(2.0, 5.0, 10.0, 20.0), modes=(("feedback", 0.3), ("hybrid", 0.1)),
                      params: RobotParams = RobotParams(), reference: Reference | None = None,
                      session_id: int = 0) -> list:
    """The Jacobian baseline holding a setpoint step at rising gains: one `setpoint_hold` result per (mode,
    damping) in modes and gain (1/s) in gains, on evaluation session session_id, with 'mode', 'damping' and
    'gain_per_s' added (`hold_numbers` drops its traces). All runs in one batch."""
    from .jacobian import JacobianConfig, JacobianController
    from .trajectories import setpoint_step

    reference = setpoint_step(params=params) if reference is None else reference
    configs = [JacobianConfig(mode=mode, gain_per_s=gain, damping=damping) for mode, damping in modes for gain in gains]
    holds = setpoint_holds(JacobianController(configs, params), reference, len(configs), params,
                           session_id=session_id)
    return [{"mode": c.mode, "damping": c.damping, "gain_per_s": c.gain_per_s, **h} for c, h in zip(configs, holds)]


def hold_numbers(hold: dict) -> dict:
    """A setpoint_hold result (or oscillation_sweep row) without its per-step traces: what is stored in JSON."""
    return {k: v for k, v in hold.items() if k not in HOLD_TRACES}
