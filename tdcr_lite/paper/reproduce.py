"""The main job: regenerate everything reproducible from the shipped tiny data into figures/.

Each stage has its module; this one runs them and collects their numbers into figures/results.json. Stages: (1)
the dataset regenerates from its stored config (`dataset_check`); (2) the robot's calibration figures
(`calibration_stage`); (3) the shipped surrogate against its baselines (`surrogate_report`: error versus horizon,
a long free run). (4) Table I and Fig. 2: the shipped policies and the swept Jacobian baseline on the robot
(`table1`). (5) The
baseline's self-excited oscillation at rising gains, against the policies, holding a setpoint step (`setpoint`).
(6) Fig. 3-5 (`sweeps`). Paths default to the repository's (`config`). Stages 1-3 and 6 need nothing from Table I:
they run in a second process (`independent_stages`) beside 4-5 and the start and ablation stages.
"""
from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from .. import data
from ..atomic import read_json, write_json
from ..robot import RobotParams
from . import calibration_stage, artefacts, config, surrogate_report
from . import run_record as run_record_module
from .coverage import letter_coverage
from .dataset_check import check_shipped_dataset, criterion as dataset_criterion, make_dataset

logger = logging.getLogger(__name__)


def independent_stages(data_path, out_dir, threads: int = 1) -> dict:
    """The stages that need nothing from Table I, in the order they run: the dataset check, the calibration, the
    surrogate against its baselines, Fig. 3-5 (the sweep policies) and Fig. 1. `reproduce` runs them in a second
    process beside Table I's stages. Returns their results, their times (s) and what they logged."""
    from ..runtime import configure_threads

    configure_threads(threads)
    times, t0 = {}, [time.perf_counter()]
    with _captured() as lines:
        results = _independent(data_path, out_dir, times, t0)
    return {**results, "stages_s": times, "log": lines}


class _Lines(logging.Handler):
    """The messages of the records it receives, in order."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.lines = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


@contextlib.contextmanager
def _captured():
    """The package's INFO messages, collected (not shown) while the block runs: the second process hands them to
    the first, which logs them in one piece, so the two processes' lines never interleave."""
    package, handler = logging.getLogger("tdcr_lite"), _Lines()
    kept = package.handlers[:], package.level, package.propagate
    package.handlers, package.propagate = [handler], False
    package.setLevel(logging.INFO)
    try:
        yield handler.lines
    finally:
        package.handlers, package.propagate = kept[0], kept[2]
        package.setLevel(kept[1])


def _independent(data_path, out_dir, times: dict, t0: list) -> dict:
    """`independent_stages`' work, its stage times into times."""
    from . import sweeps

    def lap(name: str) -> None:
        now = time.perf_counter()
        times[name], t0[0] = now - t0[0], now

    check = check_shipped_dataset(data_path)
    logger.info(f"dataset {check['path']}: {check['sessions']} sessions, {check['steps']} steps; regenerated in "
        f"{check['regenerate_s']:.1f} s, max |difference| {check['max_abs_difference']:.2e}, "
        f"{check['encoder_flip_rows']} rows with an encoder flip ({'matches' if check['matches'] else 'DOES NOT MATCH'})")
    report = calibration_stage.stage(out_dir)
    for k, v in report["numbers"].items():
        logger.info(f"  {k:28s} {v:10.3f}")
    for k, ok in report["within_targets"].items():
        logger.info(f"  target {k:21s} {'ok' if ok else 'MISSED'}")
    lap("dataset and calibration")
    logger.info("The surrogate against its baselines")
    surrogate = surrogate_report.stage(data_path, out_dir)
    lap("surrogate")
    logger.info("Fig. 3-5: the N_p and N_r sweep policies and the shipped ones, on the robot and on the surrogate")
    shipped = {name: artefacts.CHECKPOINTS[name] for name in config.SHIPPED}
    sweep = sweeps.stage(out_dir, shipped=shipped)
    calibration_stage.fig1(out_dir)
    lap("sweeps and fig1")
    return {"dataset": check, "calibration": report, "surrogate": surrogate, "sweeps": sweep}


def _table1_stages(dataset: data.Dataset, out_dir, lap) -> tuple:
    """Table I and the stages built on its runs: the start, the ablation, the setpoint hold; with the data's
    coverage of the letters. lap(name, wrote) times and logs each."""
    from . import ablation, setpoint, start, table1 as table1_stage

    logger.info("Table I: the shipped policies and the swept Jacobian baseline on the 15 trajectory-speed pairs")
    table1 = table1_stage.stage(out_dir)
    coverage = letter_coverage(dataset)
    logger.info("  the data's nearest sample to the letters (median over their points): "
        + ", ".join(f"{k} {v['tip_median_mm']:.1f} mm tip / {v['motor_median_mm']:.1f} mm motors"
                    for k, v in coverage.items() if isinstance(v, dict)))
    lap("table1", "table1.json, table1.md, fig2_tracking.png")
    logger.info("The start: reaching and holding the first reference pose, and tracking after a hold 20 mm off")
    start_report = start.stage(table1_stage.controllers({"best": table1["jacobian_sweep_best"]}), out_dir)
    lap("start", "start.json, start.png")
    logger.info("The ablation: one ingredient removed per policy, on the 15 pairs")
    ablation_report = ablation.stage(out_dir, known=table1["evaluated"])
    lap("ablation", "ablation.json, ablation.md, ablation.png")
    logger.info("Self-excited oscillation: the Jacobian baseline at rising gains and the policies holding a setpoint step")
    hold = setpoint.oscillation_stage(table1["jacobian_sweep_best"], out_dir)
    lap("setpoint hold", "setpoint_hold.json, setpoint_hold.png")
    return table1, coverage, start_report, ablation_report, hold


def reproduce(data_path=None, out_dir=None, run_record=None, processes: int = 2,
              training: dict | None = None) -> dict:
    """The main job. Returns everything it measured (also written to figures/). The timings and the code version
    go to the run record (default: build/run_record.json for the repository's figures/, else
    <out_dir>/run_record.json), never into the figures.

    With processes=2 the stages that need nothing from Table I (`independent_stages`) run in a second process
    while this one runs Table I, the start, the ablation and the setpoint hold; every run is seeded, so the
    files are the same either way (processes=1 runs them one after the other here).

    out_dir is held for one writer (`atomic.exclusive`): a second main job into the same folder is refused while
    one runs, and the temporary files a killed one left there are removed.

    training: the records {"surrogates", "policies"} of a retrain that ran first (`retrain.retrain_graph`, whose
    last task calls this), for the run record. The docs' tables are redrawn by the caller (`doc_tables.update`):
    the command line does it after this."""
    from ..atomic import exclusive

    data_path = Path(data_path or artefacts.path(artefacts.DATASET))
    if not data_path.exists():
        if data_path.resolve() != artefacts.path(artefacts.DATASET).resolve():  # a typo never makes a dataset there
            raise FileNotFoundError(f"{data_path}: dataset file not found (leave --data out to use, or make, the "
                                    "shipped one)")
        logger.info(f"{data_path} not found: generating it")
        make_dataset(config.COLLECTION, data_path, command="tdcr-lite make-data")
    dataset = data.load(data_path)  # a damaged or foreign file is refused here, before minutes of work
    with exclusive(Path(out_dir or artefacts.path(artefacts.FIGURES)), folder=True):
        return _reproduce(data_path, dataset, out_dir, training, run_record, processes)


def _reproduce(data_path: Path, dataset: data.Dataset, out_dir, training: dict | None, run_record,
               processes: int) -> dict:
    """`reproduce`, with out_dir held and the dataset at data_path loaded."""
    import concurrent.futures
    import multiprocessing
    import os

    from ..runtime import end_with_parent

    out_dir = Path(out_dir or artefacts.path(artefacts.FIGURES))
    t0 = time.perf_counter()
    stages, mark = {}, [t0]

    def lap(name: str, wrote: str) -> None:
        now = time.perf_counter()
        stages[name], mark[0] = now - mark[0], now
        logger.info(f"wrote {out_dir}/{wrote} ({now - t0:.0f} s so far)")

    pool = side = independent = None
    if processes > 1:  # spawn: a fresh interpreter, no forked torch state
        pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                      initializer=end_with_parent, initargs=(os.getpid(),))
        side = pool.submit(independent_stages, data_path, out_dir, torch.get_num_threads())
        logger.info("the dataset check, the calibration, the surrogate and Fig. 3-5 run in a second process")
    else:
        independent = independent_stages(data_path, out_dir, torch.get_num_threads())
        logger.info("\n".join(independent["log"]))
    try:
        table1, coverage, start_report, ablation_report, hold = _table1_stages(dataset, out_dir, lap)
        if pool is not None:
            independent = side.result()
            logger.info("\n".join(independent["log"]))
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)  # a failed stage here does not leave the second process running
    lap("waiting for the second process", "calibration, surrogate_horizon, fig3-5, fig1 (second process)")
    stages["independent stages (second process)" if pool else "independent stages"] = independent["stages_s"]
    results = {"dataset": independent["dataset"], "dataset_coverage": coverage,
               "calibration": independent["calibration"], "surrogate": independent["surrogate"],
               "training": training, "table1": table1, "start": start_report, "ablation": ablation_report,
               "setpoint_hold": hold, "sweeps": independent["sweeps"]}
    write_results(results, out_dir, training is not None)
    lap("results.json", "results.json")
    in_repo = out_dir.resolve() == (artefacts.REPO / artefacts.FIGURES).resolve()
    record = Path(run_record) if run_record else (artefacts.path(artefacts.RUN_RECORD) if in_repo
                                                  else out_dir / "run_record.json")
    run_record_module.write(results, record, time.perf_counter() - t0, stages, training)
    logger.info(f"wrote {record}: the run's timings and code version")
    return results


def write_results(results: dict, out_dir, retrain: bool) -> dict:
    """figures/results.json: every number of the run (each stage's as its file in out_dir stores it), with the
    seeds and configurations. Nothing in it depends on when or how fast it ran (those go to the run record), so an
    unchanged checkout reproduces it byte for byte."""
    from ..evaluation import EVAL_SEED
    from . import sweeps
    from .. import trajectories, tuning_paths

    def numbers(x):  # drop the per-run arrays; keep what JSON can hold
        if isinstance(x, dict):
            return {str(k): numbers(v) for k, v in x.items() if k not in ("results",)}
        if isinstance(x, (list, tuple)):
            return [numbers(v) for v in x]
        if isinstance(x, (np.floating, np.integer)):
            return x.item()
        if isinstance(x, np.ndarray):
            return x.tolist() if x.size <= 64 else f"array {x.shape}"
        return x if isinstance(x, (int, float, str, bool, type(None))) else str(x)

    # every stage's numbers as its own file stores them (kept when a rerun repeats them): results.json agrees with
    # them to the digit
    out_dir = Path(out_dir)
    table1, sweep, ablation_report = (read_json(out_dir / n) for n in ("table1.json", "sweeps.json", "ablation.json"))
    out = {
        "command": "tdcr-lite reproduce" + (" --retrain" if retrain else ""),
        "seeds": {"dataset": config.COLLECTION.seed, "evaluation_robot": EVAL_SEED,
                  "policy_training": {n: s.train.seed for n, s in config.SHIPPED.items()}},
        "configs": {"dataset": asdict(config.COLLECTION), "robot": RobotParams().to_dict(),
                    "policies": table1["policy_configs"], "jacobian_tuning": {"paths": list(tuning_paths.TUNING_SET),
                                                                           "speeds_mm_s": list(trajectories.SPEEDS_MM_S)},
                    "sweeps": {"n_p": list(config.N_P_VALUES), "n_r": list(config.N_R_VALUES),
                               "iterations": config.SHIPPED["augmented"].train.iterations}},
        # the measured differences move with the CPU (`dataset_check`): the run record keeps them
        "dataset": {**{k: results["dataset"][k] for k in ("path", "steps", "sessions", "matches")},
                    "criterion": dataset_criterion()},
        "dataset_coverage": results["dataset_coverage"],
        "calibration": read_json(out_dir / "calibration.json")["numbers"],
        "surrogate": read_json(out_dir / "surrogate_horizon.json")["summary"],
        "table1": {"rows": table1["rows"], "checks": table1["checks"], "training": table1["training"]},
        "start": read_json(out_dir / "start.json")["controllers"],
        "ablation": {"rows": ablation_report["rows"],
                     "augmented_over_dataset_ref_all_seed_pairs":
                         ablation_report["augmented_over_dataset_ref_all_seed_pairs"]},
        "setpoint_hold": read_json(out_dir / "setpoint_hold.json")["rows"],
        "fig3": sweep.get("fig3"), "fig4_n_r_mm": sweep["n_r_curve_mm"], "fig5_n_p_mm": sweep["n_p_curve_mm"],
        "np50_over_worst_np_ge150": sweep.get("np50_over_worst_np_ge150"),
    }
    out = numbers(out)
    write_json(out_dir / "results.json", out, repeats=sweeps.stored_repeats)
    return out
