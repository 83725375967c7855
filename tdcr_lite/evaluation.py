"""Closed-loop evaluation on the synthetic robot (never on the surrogate) and the authors' metrics.

Protocol per trajectory: pre-position (a 3 s minimum-jerk motor move to the nominal IK of the first reference
point), settle with the controller holding the first reference point, then track. Errors are measured on the
robot's noise-free, latency-free pose:

- position error: mean over steps of |p_{t+1} - p*_t| (mm): the reference logged at step t is the target of the
  observation at t + 1;
- orientation error: mean geodesic angle arccos((tr(R^T R*) - 1)/2) (deg);
- smoothness: mean |a_t - a_{t-1}| (mm/s per step), which makes oscillation visible.
Averages over trajectories are weighted by step count.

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


def _settled(controller, reference: Reference, params: RobotParams, session_id: int, seed: int, settle_s: float,
             on_step=None):
    """Pre-position a fresh robot session and settle the controller on the first reference point.

    on_step(obs, action), if given, sees every settle step's (o_t, a_t) pair. Returns (robot, o_t, reference)."""
    robot = SyntheticTDCR(params, [session_id], seed)
    ref = torch.as_tensor(reference.poses, dtype=torch.float64)
    l_start = robot.nominal.motors(torch.as_tensor(reference.config[0])).numpy()
    n_move = int(round(3.0 / params.dt_s))
    follow_motor_path(robot, np.concatenate([np.zeros((1, 9)), minimum_jerk(np.zeros(9), l_start, n_move)]))
    obs = robot.last_observation
    controller.reset()
    hold = ref[:1].expand(len(ref), 6)  # settle on the first point
    for _ in range(int(round(settle_s / params.dt_s))):
        a = controller.act(obs, hold, 0)
        if on_step is not None:
            on_step(obs, a)
        obs = robot.step(a)
    return robot, obs, ref


def _result(reference: Reference, ref: torch.Tensor, poses: torch.Tensor, actions: torch.Tensor) -> TrackingResult:
    pos, rot = pose_errors(poses, ref[:-1])
    smooth = (actions[1:] - actions[:-1]).norm(dim=-1).mean().item()
    return TrackingResult(reference.name, reference.speed_mm_s, len(poses), pos.mean().item(), rot.mean().item(),
                          smooth, poses[:, :3].numpy(), actions.numpy())


def track(controller, reference: Reference, params: RobotParams = RobotParams(), session_id: int = 0,
          seed: int = EVAL_SEED, settle_s: float = 2.0) -> TrackingResult:
    """Run a controller along one reference on a fresh robot session.

    The controller has reset() and act(obs (1, 24), reference (T, 6), t) -> action (1, 9) mm/s, where t is the
    index of the reference point the next observation should reach; it may look ahead in `reference`."""
    robot, obs, ref = _settled(controller, reference, params, session_id, seed, settle_s)
    tips, actions = [], []
    for t in range(len(ref) - 1):
        a = controller.act(obs, ref, t)
        obs = robot.step(a)
        tips.append(robot.true_pose()[0])
        actions.append(a[0])
    return _result(reference, ref, torch.stack(tips), torch.stack(actions))


@torch.no_grad()
def track_on_surrogate(controller, reference: Reference, surrogate, params: RobotParams = RobotParams(),
                       session_id: int = 0, seed: int = EVAL_SEED, settle_s: float = 2.0) -> TrackingResult:
    """The same run with the learned surrogate as the plant: what the model *predicts* the error would be.

    The robot is pre-positioned and settled exactly as in `track` while the surrogate filters the real (o, a)
    pairs; from the first tracking step on, the surrogate's own predictions are the observations (eq. 1) and the
    error is measured on its predicted pose. Only for comparing model-measured with robot-measured errors
    (Fig. 3): a controller is judged on the robot, with `track`."""
    dtype = surrogate.obs_mean.dtype
    h = [surrogate.initial_state(1)]

    def feed(o, a):
        h[0] = surrogate.core(h[0], o.to(dtype), a.to(dtype))

    _, obs, ref = _settled(controller, reference, params, session_id, seed, settle_s, on_step=feed)
    obs, h = obs.to(dtype), h[0]
    poses, actions = [], []
    for t in range(len(ref) - 1):
        a = controller.act(obs, ref, t).to(dtype)
        h, obs = surrogate.step(h, obs, a)
        poses.append(obs[0, POSE_SLICE].double())
        actions.append(a[0].double())
    return _result(reference, ref, torch.stack(poses), torch.stack(actions))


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
    rows = []
    for mode in ("feedforward",) + tuple(modes):
        for gain in ((0.0,) if mode == "feedforward" else gains):
            for damping in dampings:
                cfg = JacobianConfig(mode=mode, gain_per_s=gain, damping=damping)
                r = track(JacobianController(cfg, params), ref, params)
                rows.append({"mode": mode, "gain_per_s": gain, "damping": damping, "position_mm": r.position_mm,
                             "orientation_deg": r.orientation_deg, "smoothness_mm_s": r.smoothness_mm_s})
    best = {m: min((r for r in rows if r["mode"] == m), key=lambda r: r["position_mm"]) for m in ("feedforward",) + tuple(modes)}
    return {"rows": rows, "best": best, "tuning": {"trajectory": TUNING[0], "speed_mm_s": TUNING[1]}}


def evaluate_all(controller, references: list, params: RobotParams = RobotParams()) -> tuple[list, dict]:
    """Track every reference (e.g. the 15 trajectory-speed pairs of Table I); results and their summary."""
    results = [track(controller, ref, params) for ref in references]
    return results, summarise(results)


HOLD_TRACES = ("time_s", "tip_mm")  # the per-step arrays of a setpoint_hold result; the rest are its numbers


def setpoint_hold(controller, reference: Reference, params: RobotParams = RobotParams(), tail_s: float = HOLD_TAIL_S,
                  settle_s: float = HOLD_SETTLE_S, session_id: int = 0, seed: int = EVAL_SEED) -> dict:
    """Track a setpoint step (`trajectories.setpoint_step`) on the robot after settle_s (s) on its first point;
    measure the last tail_s seconds, where the reference stands still. Returns {'tail_peak_to_peak_mm',
    'tail_speed_rms_mm_s', 'tail_error_mm' (mean distance to the setpoint, mm), 'orientation_deg' (whole run),
    'time_s' (T,), 'tip_mm' (T, 3)}."""
    n_tail = int(round(tail_s / params.dt_s))
    target = np.asarray(reference.poses[1:, :3])
    if n_tail < 2 or n_tail >= len(target) or np.ptp(target[-n_tail:], axis=0).max() > 0:
        raise ValueError(f"setpoint_hold: the reference {reference.name!r} must stand still over the last "
                         f"tail_s = {tail_s} s of its {len(target) * params.dt_s:.1f} s")
    r = track(controller, reference, params, session_id, seed, settle_s)
    tail = r.tip_mm[-n_tail:]
    speed = np.linalg.norm(np.diff(tail, axis=0), axis=1) / params.dt_s
    return {"tail_peak_to_peak_mm": float(np.ptp(tail, axis=0).max()),
            "tail_speed_rms_mm_s": float(np.sqrt(np.mean(speed ** 2))),
            "tail_error_mm": float(np.linalg.norm(tail - target[-n_tail:], axis=1).mean()),
            "orientation_deg": r.orientation_deg,
            "time_s": np.arange(1, len(r.tip_mm) + 1) * params.dt_s, "tip_mm": r.tip_mm}


def oscillation_sweep(gains=(2.0, 5.0, 10.0, 20.0), modes=(("feedback", 0.3), ("hybrid", 0.1)),
                      params: RobotParams = RobotParams(), reference: Reference | None = None,
                      session_id: int = 0) -> list:
    """The Jacobian baseline holding a setpoint step at rising gains: one `setpoint_hold` result per (mode,
    damping) in modes and gain (1/s) in gains, on evaluation session session_id, with 'mode', 'damping' and
    'gain_per_s' added (`hold_numbers` drops its traces)."""
    from .jacobian import JacobianConfig, JacobianController
    from .trajectories import setpoint_step

    reference = setpoint_step(params=params) if reference is None else reference
    rows = []
    for mode, damping in modes:
        for gain in gains:
            ctrl = JacobianController(JacobianConfig(mode=mode, gain_per_s=gain, damping=damping), params)
            rows.append({"mode": mode, "damping": damping, "gain_per_s": gain,
                         **setpoint_hold(ctrl, reference, params, session_id=session_id)})
    return rows


def hold_numbers(hold: dict) -> dict:
    """A setpoint_hold result (or oscillation_sweep row) without its per-step traces: what is stored in JSON."""
    return {k: v for k, v in hold.items() if k not in HOLD_TRACES}
