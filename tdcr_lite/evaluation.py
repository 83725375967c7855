"""Closed-loop evaluation on the synthetic robot (never on the surrogate) and the authors' metrics.

Protocol per trajectory, the same for every controller: pre-position (a 3 s minimum-jerk motor move to the nominal
IK of the first reference point: on the true robot the tip lands tens of mm away), then the controller reaches and
holds the first reference pose on its own for HOLD_S, then tracks (`paper.start` measures each controller's hold:
at the gains its sweep picks the Jacobian cycles instead of settling, and the learned policies come closest after
1.5-4 s, then drift). The reaching error is the pose error at the end of the hold; the tracking
errors count from the first moving step. Errors are measured on the robot's noise-free, latency-free pose:

- position error: mean over steps of |p_{t+1} - p*_t| (mm): the reference logged at step t is the target of the
  observation at t + 1;
- orientation error: mean geodesic angle arccos((tr(R^T R*) - 1)/2) (deg);
- smoothness: mean |a_t - a_{t-1}| (mm/s per step), which makes oscillation visible;
- pose cost: the mean of eq. (9)'s pose terms with the authors' weights (`bptt.pose_cost`): the policies' own
  objective, which weighs 1 deg of orientation like 3.5 mm of position.
Averages over trajectories are weighted by step count.

Batched: `track_many` runs one controller on several references as one batch of robot sessions (one Python loop
for all of them); each run gets exactly the physics, noise and latency it gets alone (`track`, the batch of one).
Every controller runs in float64 (the policies and the surrogate as float64 copies, `runtime.for_evaluation`), so
a batch and a batch of one agree to rounding, and so do two CPUs (REPEAT_TOLERANCE_MM).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .atomic import STORED_RELATIVE
from .bptt import pose_cost
from .collect import preposition
from .prediction import pose_errors
from .robot import POSE_SLICE, RobotParams, SyntheticTDCR
from .runtime import EVAL_DTYPE, for_evaluation
from .trajectories import Reference

EVAL_SEED = 2000  # the evaluation sessions' seed: physics never seen in the dataset (seed 0)
HOLD_S = 8.0  # s, reaching and holding the first reference pose before tracking, the same for every controller
# How far an error repeats across CPUs. Run on torch's native (AVX2) and portable kernels, the main job's numbers
# differ by at most CROSS_KERNEL_SPREAD_MM (9e-9 relative; `python benchmarks/cross_kernel.py`), except the
# closed loops of the sweep policies with a short look-ahead (N_r = 1, 10, 25), which are chaotic: 1e-16 grows to
# 0.6 % on the robot and 2 % with the surrogate as the plant, and with them Fig. 3's fit and Fig. 4's first points
# (`paper.sweeps.CHAOTIC_RELATIVE`); so are those of most policies trained at N_p = 250 (one run of the seed study
# moves by up to 6 %, `studies.seeds.CHAOTIC_SPREAD`). A live run repeats a stored one when they agree to
# REPEAT_TOLERANCE_MM, a hundred times that spread (beside the stored number's own rounding, `atomic.STORED_RELATIVE`).
CROSS_KERNEL_SPREAD_MM = 1e-7
REPEAT_TOLERANCE_MM = 100 * CROSS_KERNEL_SPREAD_MM


def repeats(stored: float, live: float, relative: float = 0.0) -> bool:
    """Whether a live number repeats a stored one: within the stored number's rounding (`atomic.STORED_RELATIVE`)
    or REPEAT_TOLERANCE_MM, or within `relative` of it (a chaotic closed loop's measured spread)."""
    return abs(live - stored) <= max(STORED_RELATIVE * abs(stored), REPEAT_TOLERANCE_MM, relative * abs(stored))


def stored_repeats(key_path: tuple, stored: float, live: float) -> bool:
    """`repeats` as `atomic.write_json` calls it, for a file with no chaotic numbers."""
    return repeats(stored, live)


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
    reach_position_mm: float = float("nan")  # pose error at the end of the hold, before tracking
    reach_orientation_deg: float = float("nan")
    pose_cost: float = float("nan")  # mean eq. (9) pose terms, authors' weights (dimensionless)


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
    Returns (robot, o_t (B, 24), padded references (B, T_max, 6), lengths, reaching errors: position (B,) mm and
    orientation (B,) deg of the true pose against the first reference pose at the end of the hold)."""
    ref, lengths = _padded(references)
    robot = SyntheticTDCR(params, session_ids, seeds)
    if getattr(controller, "privileged", False):
        controller.attach(robot)  # the oracle (`oracle.OracleController`) plans through copies of this very robot
    if hasattr(controller, "prepare"):
        controller.prepare(references)  # settings per reference (`jacobian.SpeedScheduledJacobian`)
    preposition(robot, np.stack([r.config[0] for r in references]))
    obs = robot.last_observation
    controller.reset()
    hold = ref[:, :1].expand(ref.shape)  # settle on the first point
    for _ in range(int(round(settle_s / params.dt_s))):
        a = controller.act(obs, hold, 0)
        if on_step is not None:
            on_step(obs, a)
        obs = robot.step(a)
    reach = pose_errors(robot.true_pose()[:, None], ref[:, :1])
    return robot, obs, ref, lengths, tuple(e[:, 0] for e in reach)


def _result(reference: Reference, ref: torch.Tensor, poses: torch.Tensor, actions: torch.Tensor,
            reach: tuple) -> TrackingResult:
    pos, rot = pose_errors(poses, ref[:-1])
    smooth = (actions[1:] - actions[:-1]).norm(dim=-1).mean().item()
    cost = pose_cost(poses, ref[:-1]).mean().item()
    return TrackingResult(reference.name, reference.speed_mm_s, len(poses), pos.mean().item(), rot.mean().item(),
                          smooth, poses[:, :3].numpy(), actions.numpy(), *(float(e) for e in reach), cost)


def _results(references: list, ref: torch.Tensor, lengths: list, reach: tuple, poses: torch.Tensor,
             actions: torch.Tensor) -> list:
    """Per-run results from the batch's poses (B, T_max - 1, 6) and actions (B, T_max - 1, 9), each run cut to its
    own T_b - 1 tracking steps, with its reaching errors reach = (position (B,), orientation (B,))."""
    return [_result(r, ref[b, :n], poses[b, :n - 1], actions[b, :n - 1], (reach[0][b], reach[1][b]))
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
        active = _active(lengths, t) if shrink else n
        if active < n:
            n = active
            controller.keep_first(n)
            obs = drop(n, obs)
        a = controller.act(obs, ref[:n], t)
        obs, pose = plant_step(a)
        if actions is None:
            actions = torch.zeros(batch, n_steps, a.shape[-1], dtype=a.dtype)  # the controller's own dtype
        poses[:n, t], actions[:n, t] = pose.double(), a
    return poses, actions


def track_many(controller, references: list, params: RobotParams = RobotParams(), session_id=0, seed=EVAL_SEED,
               settle_s: float = HOLD_S) -> list:
    """Run a controller along several references at once, one fresh robot session each: [TrackingResult].

    The runs are one batch (B = len(references)) stepped together; run b sees exactly the physics, noise and
    latency it sees alone (`track`), on session session_id (int, or one per reference) with seed seed (int, or
    one per reference). References of different lengths are padded with their last pose; each run is measured
    over its own steps. The controller has reset() and act(obs (B, 24), reference (B, T, 6), t) -> action (B, 9)
    mm/s, where t is the index of the reference point the next observation should reach; it may look ahead in
    `reference`. With keep_first(n) (keep the first n rows of its batch) it also lets the runs at the end of the
    batch that have ended drop out; with prepare(references) it is told the runs' references before the first
    step. A controller that holds one configuration per run (a JacobianController over a sweep) must have them in
    the order of `references`."""
    n = len(references)
    robot, obs, ref, lengths, reach = _settled(controller, references, params, _per_run(session_id, n, "session_id"),
                                               _per_run(seed, n, "seed"), settle_s)

    def plant_step(a):
        return robot.step(a), robot.true_pose()

    def drop(k, o):
        robot.keep_first(k)
        return o[:k]

    return _results(references, ref, lengths, reach, *_closed_loop(controller, plant_step, obs, ref, lengths, drop))


def track(controller, reference: Reference, params: RobotParams = RobotParams(), session_id: int = 0,
          seed: int = EVAL_SEED, settle_s: float = HOLD_S) -> TrackingResult:
    """Run a controller along one reference on a fresh robot session: `track_many` with a batch of one."""
    return track_many(controller, [reference], params, session_id, seed, settle_s)[0]


@torch.no_grad()
def track_many_on_surrogate(controller, references: list, surrogate, params: RobotParams = RobotParams(),
                            session_id=0, seed: int = EVAL_SEED, settle_s: float = HOLD_S) -> list:
    """The same runs with the learned surrogate as the plant: what the model *predicts* the errors would be.

    The robots are pre-positioned and settled exactly as in `track_many` while the surrogate filters the real
    (o, a) pairs; from the first tracking step on, the surrogate's own predictions are the observations (eq. 1)
    and the error is measured on its predicted pose. Only for comparing model-measured with robot-measured errors
    (Fig. 3): a controller is judged on the robot, with `track_many`."""
    n, dtype, surrogate = len(references), EVAL_DTYPE, for_evaluation(surrogate)
    h = [surrogate.initial_state(n)]

    def feed(o, a):
        h[0] = surrogate.core(h[0], o.to(dtype), a.to(dtype))

    _, obs, ref, lengths, reach = _settled(controller, references, params, _per_run(session_id, n, "session_id"),
                                           _per_run(seed, n, "seed"), settle_s, on_step=feed)
    state = {"h": h[0], "obs": obs.to(dtype)}

    def plant_step(a):
        state["h"], state["obs"] = surrogate.step(state["h"], state["obs"], a.to(dtype))
        return state["obs"], state["obs"][:, POSE_SLICE]

    def drop(k, o):
        state["h"], state["obs"] = state["h"][:k], state["obs"][:k]
        return o[:k]

    poses, actions = _closed_loop(controller, plant_step, state["obs"], ref, lengths, drop)
    return _results(references, ref, lengths, reach, poses, actions.double())


def track_on_surrogate(controller, reference: Reference, surrogate, params: RobotParams = RobotParams(),
                       session_id: int = 0, seed: int = EVAL_SEED, settle_s: float = HOLD_S) -> TrackingResult:
    """`track_many_on_surrogate` with a batch of one."""
    return track_many_on_surrogate(controller, [reference], surrogate, params, session_id, seed, settle_s)[0]


SUMMARY_FIELDS = ("position_mm", "orientation_deg", "smoothness_mm_s", "pose_cost", "reach_position_mm",
                  "reach_orientation_deg")


def summarise(results: list) -> dict:
    """Step-weighted averages per speed and overall: {speed or 'average': {field: value}} for SUMMARY_FIELDS (the
    reaching errors weighted like the rest, by the run's tracking steps)."""
    out = {}
    groups = {}
    for r in results:
        groups.setdefault(r.speed_mm_s, []).append(r)
    groups["average"] = results
    for key, rs in groups.items():
        w = np.array([r.steps for r in rs], dtype=float)
        out[key] = {k: float(np.average([getattr(r, k) for r in rs], weights=w)) for k in SUMMARY_FIELDS}
    return out


def evaluate_all(controller, references: list, params: RobotParams = RobotParams()) -> tuple[list, dict]:
    """Track every reference (e.g. the 15 trajectory-speed pairs of Table I); results and their summary."""
    results = track_many(controller, references, params)
    return results, summarise(results)
