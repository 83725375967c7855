"""Which robot parameters make the Jacobian baseline fail the way the paper's does?

The paper's damped-least-squares Jacobian tracks at 24 / 33 / 44 mm and ~21 deg; on the shipped robot the best
swept variant reaches ~6 mm and ~1 deg at 23 mm/s. This script changes one group of robot parameters at a time
and prints, for each variant, the robot's calibration figures (which must stay inside their targets) and the
Jacobian's position / orientation error on the tuning figure eight (never a test letter) at 23 and 58 mm/s, for
a few gains of the feedback-only and hybrid variants. It prints figures; it asserts nothing.

    python research/jacobian_robot_levers.py [--variants NAME ...] [--reachability]
                                               [--setpoint-hold [--sessions N]] [--reachable]

The torsion variants twist the true robot's sections (`RobotParams.section_torsion_per_rad`); --reachable solves the
references' IK on each variant's true kinematics (reachable by construction) instead of the nominal model's.
--setpoint-hold prints, instead of the tracking errors, how much the baseline keeps the tip moving by itself while holding a setpoint (the main job's
`figures/setpoint_hold.json`) at rising gains: with `--variants shipped no_mocap_noise no_mocap_latency
no_mocap_noise_no_latency`, what drives that oscillation.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from dataclasses import replace

import numpy as np
import torch

from tdcr_lite import calibration
from tdcr_lite.evaluation import track
from studies.tuning import TUNING
from tdcr_lite.jacobian import JacobianConfig, JacobianController
from tdcr_lite.robot import RobotParams
from tdcr_lite.trajectories import letter

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the research folder's own helpers
from _reachable import reachable_letter
from _levers import run_recorded

VARIANTS = {  # name -> RobotParams overrides
    "shipped": {},
    "stick_slip_x2": {"static_friction_rad": 0.016, "kinetic_friction_rad": 0.005},
    "soft_tendons": {"tendon_stiffness_ratio": 4.0},
    "geometry_x4": {"angle_error_deg": 12.0, "radius_error_frac": 0.2, "length_error_frac": 0.05},
    "latency_5_7": {"latency_steps": (5, 7)},
    "mode_0p9hz": {"mode_frequency_hz": 0.9, "mode_damping_ratio": 0.08},
    "mode_0p9hz_less_creep": {"mode_frequency_hz": 0.9, "mode_damping_ratio": 0.08, "creep_fraction": 0.6},
    "mode_less_creep_latency_5_7": {"mode_frequency_hz": 0.9, "mode_damping_ratio": 0.08, "creep_fraction": 0.6,
                                    "latency_steps": (5, 7)},
    # torsion: the nominal model's bending directions and tip orientation go wrong with the configuration
    "torsion_0p1": {"section_torsion_per_rad": 0.1},
    "torsion_0p15": {"section_torsion_per_rad": 0.15},
    "torsion_0p2": {"section_torsion_per_rad": 0.2},
    "torsion_0p25": {"section_torsion_per_rad": 0.25},
    "torsion_0p35": {"section_torsion_per_rad": 0.35},
    "torsion_0p5": {"section_torsion_per_rad": 0.5},
    # what drives the self-excited oscillation (--setpoint-hold): the sensor's noise, its latency
    "no_mocap_noise": {"position_noise_mm": 0.0, "orientation_noise_deg": 0.0},
    "no_mocap_latency": {"latency_steps": (0, 0)},
    "no_mocap_noise_no_latency": {"position_noise_mm": 0.0, "orientation_noise_deg": 0.0, "latency_steps": (0, 0)},
}
CONTROLLERS = (("feedback", (3.0, 10.0, 20.0), 0.3), ("hybrid", (2.0, 5.0, 10.0), 0.1))  # mode, gains 1/s, damping
SPEEDS_MM_S = (23.0, 58.0)


def _reference(name: str, speed_mm_s: float, params: RobotParams, reachable: bool):
    return reachable_letter(name, speed_mm_s, params) if reachable else letter(name, speed_mm_s, params)


def run_variant(name: str, overrides: dict, reachable: bool = False) -> None:
    params = replace(RobotParams(), **overrides)
    t0 = time.perf_counter()
    loop, step, path = (calibration.hysteresis_loop(params), calibration.step_response(params),
                        calibration.path_dependence(params))
    print(f"\n== {name} {overrides}\n   hysteresis {100 * loop.ratio:.1f} % of travel (5-25), lag "
          f"{step.time_constant_s:.2f} s (0.1-1), path dependence {path.distance_mm:.1f} mm (>= 2)")
    for speed in SPEEDS_MM_S:
        ref = _reference(TUNING[0], speed, params, reachable)
        for mode, gains, damping in CONTROLLERS:
            cells = []
            for gain in gains:
                r = track(JacobianController(JacobianConfig(mode, gain, damping), params), ref, params)
                cells.append(f"K={gain:g}: {r.position_mm:5.1f} mm {r.orientation_deg:4.1f} deg")
            print(f"   {TUNING[0]}@{speed:g} {mode:8s} d={damping:g}  " + " | ".join(cells))
    print(f"   ({time.perf_counter() - t0:.0f} s)")


def setpoint_holds(name: str, overrides: dict, gains=(2.0, 10.0, 20.0), sessions=(0,)) -> None:
    """The setpoint hold of the main job (`evaluation.oscillation_sweep`) on a variant: how much the Jacobian
    baseline keeps the tip moving by itself over the last seconds, at rising gains, on each evaluation session
    (the main job uses session 0; others draw other physics and sensor latency)."""
    from tdcr_lite.paper.setpoint import HOLD_TAIL_S, oscillation_sweep

    t0 = time.perf_counter()
    params = replace(RobotParams(), **overrides)
    modes = tuple((mode, damping, 100.0) for mode, _, damping in CONTROLLERS)
    print(f"\n== {name} {overrides}: setpoint hold, last {HOLD_TAIL_S:g} s, peak to peak / rms speed")
    for session in sessions:
        rows = oscillation_sweep(gains, modes, params, session_id=session)
        for mode, damping, _ in modes:
            cells = [f"K={r['gain_per_s']:g}: {r['tail_peak_to_peak_mm']:5.1f} mm {r['tail_speed_rms_mm_s']:5.1f} mm/s"
                     for r in rows if r["mode"] == mode]
            print(f"   session {session} {mode:8s} d={damping:g}  " + " | ".join(cells))
    print(f"   ({time.perf_counter() - t0:.0f} s)")


def reachability(overrides: dict, speed_mm_s: float = 38.0, every: int = 20,
                 reachable: bool = False) -> tuple[float, float]:
    """How closely the variant's true robot can reach every `every`-th pose of the test letters' references: mean
    residual position (mm) and orientation (deg), what no controller can beat there."""
    from tdcr_lite.path_ik import true_reach_error
    from tdcr_lite.trajectories import LETTERS

    params = replace(RobotParams(), **overrides)
    poses = np.concatenate([_reference(n, speed_mm_s, params, reachable).poses[::every] for n in LETTERS])
    pos, ori = true_reach_error(poses, params)
    return float(pos.mean()), float(ori.mean())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a busy 2-core machine)")
    ap.add_argument("--reachability", action="store_true",
                    help="only print how closely the true robot can reach the letters' references (no tracking)")
    ap.add_argument("--setpoint-hold", action="store_true",
                    help="only the setpoint hold at rising gains (self-excited oscillation), no tracking")
    ap.add_argument("--sessions", type=int, default=1,
                    help="with --setpoint-hold: evaluation sessions 0 .. N-1 (other physics and latency draws)")
    ap.add_argument("--reachable", action="store_true",
                    help="solve the references' IK on each variant's true kinematics (default: the nominal model's)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    for name in args.variants:
        if args.setpoint_hold:
            setpoint_holds(name, VARIANTS[name], sessions=range(args.sessions))
        elif args.reachability:
            pos, ori = reachability(VARIANTS[name], reachable=args.reachable)
            print(f"{name:28s} best reachable: {pos:5.2f} mm {ori:5.2f} deg (mean over the letters at 38 mm/s)")
        else:
            run_variant(name, VARIANTS[name], args.reachable)


if __name__ == "__main__":
    run_recorded(main, __file__)
