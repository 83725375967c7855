"""Exercises of the course with automatic feedback: each checker runs the student's function on random and edge
inputs against the package's implementation, names the typical mistake when it recognises one, and says
"correct" otherwise.

A notebook cell defines the function (its body raising NotImplementedError until written, or, in a find-the-bug
exercise, a plausible implementation with one planted bug that its checker names), then calls
`solution_or(fn)` (with TDCR_SOLUTIONS=1, as in CI, the reference solution from notebooks/solutions/ replaces it)
and the checker. A checker returns True when the answer is right and prints one line either way.

The committed notebooks are the student's copy: they store no checker's verdict and no printout of the package's
implementation (`course.student_copy`). So the test suite, which runs them with the reference solutions, cannot
compare a stored "correct": with TDCR_SOLUTIONS=1 a checker that fails raises instead (`graded`), and so does a
follow-up comparison (`confirm`). `show_implementation` prints the package's code only once the check passed.
"""
from __future__ import annotations

import functools
import importlib.util
import inspect
import math
from pathlib import Path

import numpy as np
import torch

from .. import bptt
from ..actions import constrain_action
from ..data import Normalization
from ..jacobian import JacobianConfig, JacobianController, damped_least_squares
from ..policy import Policy, PolicyConfig
from ..runtime import switch
from ..surrogate import Surrogate, SurrogateConfig

SOLUTIONS_ENV = "TDCR_SOLUTIONS"  # set to 1 to run every exercise with its reference solution


NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"  # the course's folder in this checkout


def solutions_on() -> bool:
    """TDCR_SOLUTIONS=1 (`runtime.switch`: 0 or unset off, anything else refused)."""
    return switch(SOLUTIONS_ENV)


def solution_or(fn, folder="solutions"):
    """fn, or with TDCR_SOLUTIONS=1 the function of the same name from folder/<name>.py: relative to the current
    folder (a notebook's), else to the course's notebooks/ folder."""
    if not solutions_on():
        return fn
    path = Path(folder) / f"{fn.__name__}.py"
    if not path.is_file() and not path.is_absolute():
        path = NOTEBOOKS / path
    if not path.is_file():
        raise FileNotFoundError(f"{SOLUTIONS_ENV}=1: no reference solution {path} for {fn.__name__}; run from "
                                "notebooks/, or unset TDCR_SOLUTIONS to use your own function")
    spec = importlib.util.spec_from_file_location(f"solution_{fn.__name__}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, fn.__name__)


def graded(check):
    """A checker that, with TDCR_SOLUTIONS=1 (the test suite), raises when the reference solution fails it."""
    @functools.wraps(check)
    def run(fn) -> bool:
        ok = check(fn)
        if not ok and solutions_on():
            raise AssertionError(f"{check.__name__}: the reference solution in notebooks/solutions/ fails its check")
        return ok
    return run


def confirm(claim: str, holds: bool) -> bool:
    """Print 'claim: True/False' (a comparison a notebook makes once the student's check passed); with
    TDCR_SOLUTIONS=1 a False raises, as `graded` does."""
    holds = bool(holds)
    print(f"{claim}: {holds}")
    if not holds and solutions_on():
        raise AssertionError(f"{claim}: False with the reference solutions")
    return holds


def show_implementation(passed: bool, *objects, start: str | None = None, end: str | None = None) -> None:
    """Print the package's source of objects once the student's check passed (start, end: print only the lines
    from the first line containing start up to the one containing end); before that, say where it will appear."""
    names = ", ".join(o.__qualname__ for o in objects)
    if not passed:
        print(f"The package's {names} appears here once your check above passes.")
        return
    for o in objects:
        source = inspect.getsource(o)
        if start is not None:
            source = source[source.index(start):]
        if end is not None:
            source = source[:source.index(end)]
        print(source)


class NotYet(ValueError):
    """An answer the checker knows to be wrong before comparing values; the message says why."""


class WrongShape(NotYet):
    """An answer of the wrong shape: the checker says which shape it expected."""


def _shaped(out, shape: tuple):
    """out as a tensor, or WrongShape when its shape is not `shape`."""
    out = torch.as_tensor(out)
    if tuple(out.shape) != tuple(shape):
        raise WrongShape(f"expected a result of shape {tuple(shape)}, got {tuple(out.shape)}")
    return out


def _number(x) -> float:
    """A result as a float, a tensor's value without its graph."""
    return float(x.detach()) if isinstance(x, torch.Tensor) else float(x)


def _raised(name: str, exc: Exception, on_error=None) -> str:
    """One line on an error the student's code raised: where (the last line outside the package and torch), what,
    and a hint when on_error(exc) recognises it."""
    import traceback

    package, torch_dir = Path(__file__).resolve().parents[1], Path(torch.__file__).resolve().parent
    frames = [f for f in traceback.extract_tb(exc.__traceback__)
              if not Path(f.filename).resolve().is_relative_to(package)
              and not Path(f.filename).resolve().is_relative_to(torch_dir)]
    where = f" at line {frames[-1].lineno} ({(frames[-1].line or '').strip()})" if frames else ""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    hint = on_error(exc) if on_error is not None else None
    return (f"{name}: not yet: your function raised {type(exc).__name__}{where}: {message}"
            + (f". {hint}" if hint else ""))


def _verdict(name: str, fn, run, reference, wrong: dict, rtol: float = 1e-9, accepted: dict | None = None,
             gradient=None, inputs: tuple = (), on_error=None) -> bool:
    """Compare run(fn) with reference (a float); name the closest typical mistake in wrong {hint: value or tuple of
    values}.

    accepted {note: value}: other readings of the exercise that are right too. gradient(out, note), for an
    exercise whose result is differentiated: given run's output (a tensor) and the matched reading (None for the
    reference), a hint when the answer's gradient is not the reference's, else None. inputs: tensors the answer
    must leave as they were. on_error(exc): a hint for an error the answer raised, if it recognises it."""
    before = [x.detach().clone() for x in inputs]
    try:
        out = run(fn)
        got = _number(out)
    except NotImplementedError:
        print(f"{name}: not implemented yet (write the body of {name} in the cell above)")
        return False
    except NotYet as err:
        print(f"{name}: not yet: {err}")
        return False
    except Exception as exc:  # the student's code failed: say where and what, never a traceback from the checker
        print(_raised(name, exc, on_error))
        return False
    if any(not torch.equal(x, b) for x, b in zip(inputs, before)):
        print(f"{name}: not yet: your function changed its input in place; work on a copy (for example with "
              "torch.where, or x.clone()), since the caller still needs the original")
        return False
    readings = {None: reference, **(accepted or {})}
    matched = next((note for note, value in readings.items()
                    if abs(got - value) <= rtol * max(1.0, abs(value))), ...)
    if matched is not ...:
        hint = gradient(out, matched) if gradient is not None else None
        if hint:
            print(f"{name}: not yet: the value is right, but {hint}")
            return False
        print(f"{name}: correct" + (f" ({matched})" if matched else ""))
        return True
    for hint, values in wrong.items():  # a hint may stand for several answers that come out the same
        if any(abs(got - value) <= 1e-6 * max(1.0, abs(value)) for value in np.atleast_1d(values)):
            print(f"{name}: not yet. {hint}")
            return False
    print(f"{name}: not yet: got {got:.6g}, expected {reference:.6g}")
    return False


def _gradient_hint(out, leaves: list, references: list, detached: str) -> str | None:
    """Why the answer's gradient (of the scalar out with respect to leaves) is none of the accepted ones
    (references: one list of gradients per accepted way), or None. detached: what a gradient that arrives but
    differs usually means for this exercise."""
    if not isinstance(out, torch.Tensor):
        return ("it is a Python number (.item() or float() ends the graph): return the tensor, so that the gradient "
                "flows back through it")
    if not out.requires_grad:
        return ("no gradient reaches it: it was computed under torch.no_grad(), or detached; training "
                "differentiates this result, so compute it with the graph kept")
    grads = torch.autograd.grad(out, leaves, allow_unused=True)
    if any(g is None for g in grads):
        return "part of the model gets no gradient: " + detached
    if not any(all(torch.allclose(g, r, rtol=1e-6, atol=1e-9) for g, r in zip(grads, reference))
               for reference in references):
        return "its gradient is not the reference's: " + detached
    return None


def _gradients(value, leaves: list) -> list:
    """d value / d leaves (a list of tensors, zeros where a leaf does not enter)."""
    grads = torch.autograd.grad(value, leaves, allow_unused=True)
    return [torch.zeros_like(x) if g is None else g for g, x in zip(grads, leaves)]


# ------------------------------------------------------------------ notebook 00: the action constraint, a motor path
@graded
def check_action_constraint(fn) -> bool:
    """fn(a (B, 9) mm/s, max_speed_mm_s) -> the constrained action (B, 9), against `actions.constrain_action`, on
    random commands, some within the limit and some far beyond it."""
    a = torch.randn(6, 9, dtype=torch.float64, generator=torch.Generator().manual_seed(5)) * torch.tensor(
        [[1.0], [3.0], [10.0], [30.0], [0.5], [60.0]], dtype=torch.float64)
    limit = 4.0 * 3.141592653589793

    def score(out):
        return _number((out * torch.arange(1, 10, dtype=torch.float64)).sum() + 10.0 * out.abs().sum())

    def rescaled(x):
        return x / torch.clamp(x.abs().amax(-1, keepdim=True) / limit, min=1.0)

    def grouped(x, axis=-1):
        view = x.unflatten(-1, (3, 3))
        return (view - view.mean(axis, keepdim=True)).flatten(-2)

    wrong = {"Each group of three tendons is centred on its own mean, not the 9-vector on one mean.":
                 score(rescaled(a - a.mean(-1, keepdim=True))),
             "The groups are consecutive: tendons 0-2 drive section 1, 3-5 section 2, 6-8 section 3. Centre each "
             "over its own three (the last axis of a.unflatten(-1, (3, 3))), not across the sections.":
                 score(rescaled(grouped(a, axis=-2))),
             "Centre first, then rescale: centring changes the largest speed, so a rescale before it can leave "
             "the limit exceeded.": score(grouped(rescaled(a))),
             "Rescale the whole vector uniformly (it keeps its direction); clipping each motor changes it.":
                 score(grouped(a).clamp(-limit, limit)),
             "Centre each group first: antagonistic tendons sum to zero.": score(rescaled(a))}
    return _verdict("action_constraint", fn, lambda f: score(f(a, limit)), score(constrain_action(a, limit)), wrong)


def _servo_setup():
    """Two robots of different sessions, and a planned motor path (T + 1, 9) mm from the current lengths to home
    and a hold: its first part faster than the motors can go, so that the command's speed limit matters."""
    from ..calibration import home_config
    from ..collect import minimum_jerk
    from ..robot import RobotParams, SyntheticTDCR

    params = RobotParams()
    robot = lambda: SyntheticTDCR(params, session_ids=[0, 3], seed=1)  # noqa: E731  (a fresh robot per answer)
    home = robot().nominal.motors(torch.as_tensor(home_config())).numpy()
    path = np.concatenate([np.zeros((1, 9)), minimum_jerk(np.zeros(9), home, 20), np.repeat(home[None], 30, 0)])
    return robot, path, params.dt_s


@graded
def check_follow_path(fn) -> bool:
    """fn(robot, path_mm (T + 1, 9)) -> the robot's true tip positions (B, T, 3) mm after each of its T steps, driving
    it with the deadbeat motor servo of `collect.follow_motor_path`: each step commands (next planned lengths -
    measured lengths) / dt; against that function on two sessions of a fresh robot."""
    from ..collect import follow_motor_path
    from ..robot import POSE_SLICE

    robot, path, dt = _servo_setup()

    def score(tips):
        return float((torch.as_tensor(np.asarray(tips)) * torch.arange(1, 4, dtype=torch.float64)).sum())

    def variant(command, record="true"):
        r, tips = robot(), []
        meas = r.last_observation[:, :9]
        for t in range(len(path) - 1):
            if record == "before":
                tips.append(r.true_pose()[:, :3])
            obs = r.step(command(torch.as_tensor(path), t, meas))
            meas = obs[:, :9]
            if record != "before":
                tips.append(obs[:, POSE_SLICE][:, :3] if record == "mocap" else r.true_pose()[:, :3])
        return score(torch.stack(tips, 1))

    servo = lambda p, t, m: (p[t + 1] - m) / dt  # noqa: E731  (the answer's command, to vary what it records)
    reference = score(follow_motor_path(robot(), path)["true_pose"][:, 1:, :3])
    wrong = {"One step behind: either the tip is recorded before robot.step(...) moves it, or the command goes to "
             "path[t], where the robot should already be (the two differ by micrometres). Record robot.true_pose() "
             "after each step, and command path[t + 1].":
                 (variant(servo, record="before"), variant(lambda p, t, m: (p[t] - m) / dt)),
             "Record the robot's true tip, robot.true_pose()[:, :3]: the observation's pose is the noisy, delayed "
             "motion-capture reading.": variant(servo, record="mocap"),
             "The command is where to go minus where you are, (path[t + 1] - measured) / dt: the sign is flipped.":
                 variant(lambda p, t, m: (m - p[t + 1]) / dt),
             "Close the loop on the measured motor lengths: (path[t + 1] - l_measured) / dt. The planned differences "
             "alone never catch up once the speed limit has held a motor back.":
                 variant(lambda p, t, m: (p[t + 1] - p[t]).expand(m.shape) / dt),
             "An action is a velocity, mm/s: divide the length to go by dt.": variant(lambda p, t, m: p[t + 1] - m)}
    shape = (2, len(path) - 1, 3)  # two sessions, T steps, x y z
    return _verdict("follow_path", fn, lambda f: score(_shaped(f(robot(), path), shape)), reference, wrong)


# ------------------------------------------------------------------ notebook 01: the residual step (eq. 1)
@graded
def check_surrogate_step(fn) -> bool:
    """fn(surrogate, h (B, L, H), obs (B, 24), action (B, 9)) -> (h_{t+1}, o_{t+1}) of eq. (1), against
    `Surrogate.step` on a small random float64 model: the values, and their gradient with respect to the model's
    weights and the state h (what training and BPTT differentiate)."""
    pol, sur, win, _ = _rollout_setup(seed=1)
    sur.requires_grad_(True)
    h = torch.randn(2, sur.state_layers, sur.config.hidden, dtype=torch.float64,
                    generator=torch.Generator().manual_seed(2)).requires_grad_()
    obs, action = win.obs[:, -1], win.actions[:, -1]
    leaves = [h, *sur.parameters()]

    def score(out):
        h_next, o_next = out
        return torch.as_tensor(o_next).sum() + 1000.0 * torch.as_tensor(h_next).sum()

    reference = score(sur.step(h, obs, action))
    grads = _gradients(reference, leaves)
    with torch.no_grad():
        h_next = sur.core(h, obs, action)
        wrong = {"Eq. (1) is residual: o_{t+1} = o_t + ..., the head predicts the change.":
                     float(score((h_next, sur.delta_std * sur.head(h_next[:, -1])))),
                 "The head's output is normalised: multiply it by surrogate.delta_std.":
                     float(score((h_next, obs + sur.head(h_next[:, -1])))),
                 "The head reads the new state h_{t+1}, not h_t.":
                     float(score((h_next, obs + sur.delta_std * sur.head(h[:, -1]))))}
    hint = ("an output detached (.detach(), torch.no_grad(), or a tensor made anew from its values) cuts the path "
            "from the loss back to the weights and to h_t")
    return _verdict("surrogate_step", fn, lambda f: score(f(sur, h, obs, action)), _number(reference), wrong,
                    gradient=lambda out, _: _gradient_hint(out, leaves, [grads], hint))


@graded
def check_surrogate_loss(fn) -> bool:
    """fn(surrogate, obs (B, N_i + N_p, 24), act (B, N_i - 1 + N_p, 9), warmup N_i, weights (24,)) -> the
    training loss of the surrogate: a warm-up on N_i - 1 real pairs, then N_p auto-regressive steps (each
    prediction fed back, the logged actions applied), the weighted squared error of every predicted step; against
    `train_surrogate.rollout_loss` on a small random float64 model: the value, and its gradient with respect to
    the model's weights (the warm-up with or without a gradient)."""
    from ..train_surrogate import rollout_loss

    _, sur, _, _ = _rollout_setup(seed=3)
    sur.requires_grad_(True)
    g = torch.Generator().manual_seed(8)
    warmup, n_p = 4, 5
    obs = torch.randn(3, warmup + n_p, 24, generator=g, dtype=torch.float64) * 5
    act = torch.randn(3, warmup - 1 + n_p, 9, generator=g, dtype=torch.float64)
    weights = torch.rand(24, generator=g, dtype=torch.float64) + 0.5
    leaves = list(sur.parameters())

    def variant(teacher_forced=False, shift=0, weighted=True, warmup_gradient=False):
        with torch.set_grad_enabled(warmup_gradient):
            h = sur.filter(obs[:, : warmup - 1], act[:, : warmup - 1])
        o, preds = obs[:, warmup - 1], []
        for k in range(n_p):
            h, o = sur.step(h, obs[:, warmup - 1 + k] if teacher_forced else o, act[:, warmup - 1 + k])
            preds.append(o)
        target = obs[:, warmup - shift: warmup - shift + n_p]
        return ((torch.stack(preds, 1) - target) ** 2 * (weights if weighted else 1.0)).sum(-1).mean()

    reference = rollout_loss(sur, obs, act, warmup, weights)[0]
    accepted = [_gradients(reference, leaves), _gradients(variant(warmup_gradient=True), leaves)]
    wrong = {"Feed the prediction back: after the warm-up the model never sees a real observation "
             "(teacher forcing trains a one-step model).": _number(variant(teacher_forced=True)),
             "The target is one step off: the prediction after action t is o_{t+1}, obs[:, warmup + k].":
                 _number(variant(shift=1)),
             "Weigh each observation's squared error by its weight before summing.": _number(variant(weighted=False))}
    hint = ("a state or prediction detached inside the rollout cuts the path through the steps that follow: the "
            "loss must reach the weights through every predicted step")
    return _verdict("surrogate_loss", fn, lambda f: f(sur, obs, act, warmup, weights), _number(reference), wrong,
                    gradient=lambda out, _: _gradient_hint(out, leaves, accepted, hint))


# ------------------------------------------------------------------ notebook 02: the rollout (eq. 5, 1, 9, 7)
def _rollout_setup(seed: int = 0):
    """A small float64 surrogate, policy and window with a reference that differs from the measured path."""
    g = torch.Generator().manual_seed(seed)
    norm = Normalization(torch.randn(24, generator=g).double().numpy() * 10, torch.rand(24, generator=g).double().numpy() + 0.5,
                         torch.zeros(9).double().numpy(), torch.rand(9, generator=g).double().numpy() + 0.5,
                         torch.zeros(24).double().numpy(), torch.rand(24, generator=g).double().numpy() * 0.1 + 0.01, [0])
    torch.manual_seed(seed)
    sur = bptt.frozen(Surrogate(SurrogateConfig(hidden=8, head_hidden=8, dropout=0.0), norm).double())
    pol = Policy(PolicyConfig(hidden=8, layers=1, lookahead=3, state_dim=8), norm).double()
    n_steps = 6
    window = bptt.Window(torch.randn(2, 5, 24, generator=g, dtype=torch.float64) * 5,
                         torch.randn(2, 4, 9, generator=g, dtype=torch.float64),
                         torch.randn(2, n_steps + 3, 6, generator=g, dtype=torch.float64) * 5)
    return pol, sur, window, n_steps


def stepwise_objective(pol, sur, win, n_steps, w, scale=None, first_exponent=0, target_shift=0, raw_delta=False,
                       detach_state=False):
    """J of eq. (7) written step by step, the cost of each step inside the loop: the plain reading of the equations
    that `bptt.rollout` computes with the costs vectorised after the loop. The knobs give the typical mistakes
    (the normalisation, the discount's first exponent, the target's index, a state detached at every step:
    truncated BPTT) and the other reading of Delta a (raw_delta: the policy's output of eq. (5) itself, before
    the constraint, instead of a_t - a_{t-1}); the defaults are eq. (7) as the package computes it."""
    h, obs, a_prev = bptt.warm_start(sur, win)
    total = 0.0
    for i in range(n_steps):
        delta = pol(obs, h[:, -1], a_prev, win.references[:, i:i + pol.config.lookahead])
        a = constrain_action(a_prev + delta)
        h, obs = sur.step(h, obs, a)
        if detach_state:
            h, obs = h.detach(), obs.detach()
        target = win.references[:, min(i + target_shift, win.references.shape[1] - 1)]
        total = total + w.discount ** (i + first_exponent) * bptt.step_cost(
            obs, target, delta if raw_delta else a - a_prev, w, pol.config.position_only, a)
        a_prev = a
    return total.mean() * (1.0 / n_steps if scale is None else scale)


RAW_DELTA = ("Delta a read as the policy's output, before the constraint; the package penalises a_t - a_{t-1} "
             "after it, which differs only where the constraint acts")


@graded
def check_rollout_objective(fn) -> bool:
    """fn(policy, surrogate, window, n_steps, weights) -> J of eq. (7) (a scalar tensor), against `bptt.rollout`
    in float64 with lambda = 0.9: the value, and its gradient with respect to the policy's weights (eq. 10).
    Delta a may be read either way (eq. 5's output, or a_t - a_{t-1})."""
    pol, sur, win, n = _rollout_setup()
    w = bptt.CostWeights(discount=0.9)
    leaves = list(pol.parameters())
    reference = bptt.rollout(pol, sur, win, n, w).objective
    raw = stepwise_objective(pol, sur, win, n, w, raw_delta=True)
    grads = {None: _gradients(reference, leaves), RAW_DELTA: _gradients(raw, leaves)}
    with torch.no_grad():
        wrong = {"Forgot the 1/N_p of eq. (7).": float(stepwise_objective(pol, sur, win, n, w, scale=1.0)),
                 "The discount's exponent starts at 0 (lambda^(i-1) for i = 1..N_p), not at 1.":
                     float(stepwise_objective(pol, sur, win, n, w, first_exponent=1)),
                 "The target is one step off: the prediction after action i is compared with references[:, i].":
                     float(stepwise_objective(pol, sur, win, n, w, target_shift=1))}
    hint = ("a state detached inside the loop (truncated BPTT) cuts the paths through later steps that eq. (10) "
            "sums over: keep h and o_hat in the graph from step to step")

    def on_error(exc):  # a shape error in the policy's call: name the call and each argument's shape
        if isinstance(exc, (RuntimeError, IndexError)) and any(
                m in str(exc) for m in ("mat1 and mat2", "size of tensor", "shape", "dimension")):
            return ("The policy's call is policy.act(obs, h[:, -1], a_prev, ref): obs (B, 24), the top layer "
                    f"h[:, -1] (B, H) of h (B, L, H), a_prev (B, 9), and ref = window.references[:, i:i + N_r] "
                    f"(B, N_r, 6) with N_r = policy.config.lookahead = {pol.config.lookahead}")
        return None

    return _verdict("rollout_objective", fn, lambda f: f(pol, sur, win, n, w), _number(reference), wrong,
                    accepted={RAW_DELTA: _number(raw)},
                    gradient=lambda out, note: _gradient_hint(out, leaves, [grads[note]], hint), on_error=on_error)


def two_step_pieces(seed: int = 0, discount: float = 0.9) -> tuple:
    """A two-step rollout of the small float64 policy on one window: (its `gradients.step_jacobians` pieces, the
    autograd gradient of its J (P,), the discount lambda)."""
    from .gradients import flat_parameters, step_jacobians

    pol, sur, win, _ = _rollout_setup(seed)
    one = bptt.Window(win.obs[:1], win.actions[:1], win.references[:1])
    w = bptt.CostWeights(discount=discount)
    leaves = [q for q in pol.parameters() if q.requires_grad]
    grad = torch.cat([g.flatten() for g in torch.autograd.grad(bptt.rollout(pol, sur, one, 2, w).objective, leaves)])
    assert grad.shape == flat_parameters(pol).shape
    return step_jacobians(pol, sur, one, 2, w), grad, discount


@graded
def check_two_step_gradient(fn) -> bool:
    """fn(dl, jac_x, jac_mu, discount) -> grad_mu J (P,) of eq. (10) for N_p = 2 from the per-step pieces
    (`gradients.step_jacobians`: dl[i - 1] = dl_i/dx_i, jac_x[i - 1] = dF_i/dx_{i-1}, jac_mu[i - 1] = dF_i/dmu),
    against autograd's gradient of the same rollout's J."""
    pieces, grad, lam = two_step_pieces()
    dl, jx, jm = pieces["dl"], pieces["jac_x"], pieces["jac_mu"]
    direction = torch.randn(grad.shape, generator=torch.Generator().manual_seed(21), dtype=grad.dtype)

    def score(g):
        return _number(_shaped(g, grad.shape) @ direction)

    direct1, direct2, through = dl[0] @ jm[0], dl[1] @ jm[1], dl[1] @ jx[1] @ jm[0]
    wrong = {"The path from the first action to the second error is missing (dl_2/dx_2 dF_2/dx_1 dF_1/dmu): "
             "that is truncated BPTT, every path of eq. (10) counts.": score((direct1 + lam * direct2) / 2),
             "The discount is missing: the second step's terms carry lambda.":
                 score((direct1 + direct2 + through) / 2),
             "The discount sits on the wrong step: lambda^(i-1), so the first step's terms carry lambda^0 = 1.":
                 score((lam * direct1 + direct2 + through) / 2),
             "The 1/N_p of eq. (10) is missing (N_p = 2).": score(direct1 + lam * (direct2 + through)),
             "The path through the state takes dF_2/dx_1 (jac_x[1]): the Jacobian of the step that carries x_1 on "
             "to x_2, not the first step's.": score((direct1 + lam * (direct2 + dl[1] @ jx[0] @ jm[0])) / 2),
             "The path through the state is counted at the first error too: the first action reaches the first "
             "error directly only.": score((direct1 + dl[0] @ jx[1] @ jm[0] + lam * (direct2 + through)) / 2)}

    def on_error(exc):
        if isinstance(exc, RuntimeError) and ("mat1 and mat2" in str(exc) or "size mismatch" in str(exc)
                                              or "shapes cannot be multiplied" in str(exc)):
            return ("multiply left to right from the error back to the parameters: dl_i/dx_i (S,) @ dF_i/dx_{i-1} "
                    "(S, S) @ ... @ dF_j/dmu (S, P)")
        return None

    return _verdict("two_step_gradient", fn, lambda f: score(f(dl, jx, jm, lam)), score(grad), wrong, rtol=1e-8,
                    on_error=on_error)


@graded
def check_central_difference(fn) -> bool:
    """fn(objective, theta (P,), direction (P,), eps) -> the derivative of objective(theta) along direction by a
    central difference, (J(theta + eps d) - J(theta - eps d)) / (2 eps), on the rollout objective of a small float64
    policy (its parameters flattened), against that formula."""
    from .gradients import flat_parameters, objective_at

    pol, sur, win, n = _rollout_setup(seed=4)
    w = bptt.CostWeights(discount=0.9)
    theta = flat_parameters(pol).detach()
    d = torch.randn(theta.shape, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    d, eps = d / d.norm(), 1e-3

    def objective(x):
        return float(objective_at(pol, sur, win, n, x, w))

    plus, minus, here = objective(theta + eps * d), objective(theta - eps * d), objective(theta)
    ones = torch.ones_like(theta)
    wrong = {"A one-sided difference (J(theta + eps d) - J(theta)) / eps is only first-order accurate: use both sides.":
                 (plus - here) / eps,
             "Divide by the distance between the two points, 2 eps.": (plus - minus) / eps,
             "Step along the direction d, theta +- eps d, not every parameter by eps.":
                 (objective(theta + eps * ones) - objective(theta - eps * ones)) / (2 * eps)}
    return _verdict("central_difference", fn, lambda f: f(objective, theta, d, eps), (plus - minus) / (2 * eps), wrong,
                    rtol=1e-7)


# ------------------------------------------------------------------ notebook 03: the mixing mask, then one augmented frame
def _augmenter():
    """An augmenter with the paper's settings on 8 random windows of 40 measured poses: (aug, base (B, 40, 6))."""
    from ..augmentation import AugmentationConfig, ReferenceAugmenter

    g = torch.Generator().manual_seed(6)
    start = torch.randn(8, 6, generator=g, dtype=torch.float64) * torch.tensor([50.0] * 3 + [0.3] * 3, dtype=torch.float64)
    steps = torch.randn(8, 40, 6, generator=g, dtype=torch.float64) * torch.tensor([1.0] * 3 + [0.01] * 3, dtype=torch.float64)
    base = start[:, None] + torch.cumsum(steps, 1)
    return ReferenceAugmenter(start, AugmentationConfig(step_probability=0.2), torch.Generator().manual_seed(7)), base


@graded
def check_masked_base(fn) -> bool:
    """fn(aug, base (B, k, 6)) -> the masked base (B, k, 6): per sample and perturbed dimension (x, y, z, rx, ry),
    the measured path where aug.mask is True, else the first pose aug.start; rz always from the path. Against
    `ReferenceAugmenter.components['base']`."""
    aug, base = _augmenter()
    aug.extend(base)
    weights = torch.arange(1, 7, dtype=torch.float64) * torch.tensor([1.0] * 3 + [100.0] * 3, dtype=torch.float64)

    def score(masked):
        return _number((masked * weights).sum())

    def variant(mask, first, dims=5):
        out = base.clone()
        out[..., :dims] = torch.where(mask[:, None, :dims], base[..., :dims], first[:, None, :dims])
        return score(out)

    mask6 = torch.cat([aug.mask, torch.zeros_like(aug.mask[:, :1])], -1)  # rz masked too, with the draw "hold"
    wrong = {"The mask is the other way round: M_d = 1 follows the path, M_d = 0 holds the first pose.":
                 variant(~aug.mask, aug.start),
             "The first pose is T_t, the pose the window starts from (aug.start), not the first reference frame "
             "base[:, 0].": variant(aug.mask, base[:, 0]),
             "Only x, y, z, rx and ry are masked (aug.mask has 5 columns): rz always follows the path.":
                 variant(mask6, aug.start, dims=6)}
    return _verdict("masked_base", fn, lambda f: score(_shaped(f(aug, base), base.shape)), score(aug.components["base"]),
                    wrong, inputs=(base,))


@graded
def check_random_walk(fn) -> bool:
    """fn(uniform (k, 2, B, 5), p_step, step_scale (5,), walk_before (B, 5)) -> the random walk's value after each
    of the k frames, (B, k, 5), against `augmentation.random_walk` (what `ReferenceAugmenter.extend` runs), with
    p_step = 0.2 so that jumps are frequent."""
    from ..augmentation import random_walk

    g = torch.Generator().manual_seed(12)
    k, batch, p_step = 30, 4, 0.2
    uniform = torch.rand(k, 2, batch, 5, generator=g, dtype=torch.float64)
    scale = torch.tensor([20.0, 20.0, 20.0, 0.1, 0.1], dtype=torch.float64)
    before = (torch.rand(batch, 5, generator=g, dtype=torch.float64) - 0.5) * scale
    weights = torch.arange(1, 6, dtype=torch.float64) * torch.tensor([1.0] * 3 + [100.0] * 2, dtype=torch.float64)
    steps = torch.arange(1, k + 1, dtype=torch.float64)[:, None]

    def score(walk):
        return _number((torch.as_tensor(walk) * weights * steps).sum())

    def variant(jump=None, size=None, start=before, accumulate=True):
        jump = uniform[:, 0] < p_step if jump is None else jump
        size = (2 * uniform[:, 1] - 1) * scale if size is None else size
        moves = jump * size
        return score((start[None] + (torch.cumsum(moves, 0) if accumulate else moves)).transpose(0, 1))

    wrong = {"Each frame jumps only with probability p_step: m_k = 1 where uniform[:, 0] < p_step.":
                 variant(jump=torch.ones_like(uniform[:, 0], dtype=torch.bool)),
             "The mask is the other way round: a jump happens where the draw is *below* p_step (probability p_step).":
                 variant(jump=uniform[:, 0] >= p_step),
             "A jump's size is uniform on (-A, A): (2 u - 1) A, not u A.": variant(size=uniform[:, 1] * scale),
             "uniform[:, 0] decides the jump and uniform[:, 1] its size, not the other way round.":
                 variant(jump=uniform[:, 1] < p_step, size=(2 * uniform[:, 0] - 1) * scale),
             "The walk adds up: its value at a frame is the sum of every jump so far (torch.cumsum over the frames).":
                 (variant(accumulate=False), variant(start=torch.zeros_like(before), accumulate=False)),
             "The walk goes on from where it stood: start from walk_before, not from zero.":
                 variant(start=torch.zeros_like(before))}
    return _verdict("random_walk", fn,
                    lambda f: score(_shaped(f(uniform, p_step, scale, before), (batch, k, 5))),
                    score(random_walk(uniform, p_step, scale, before)), wrong, inputs=(uniform, before))


@graded
def check_augmented_position(fn) -> bool:
    """fn(aug, base_i (B, 6), i, walk_i (B, 5)) -> the position (B, 3) mm of augmented frame i (counted from 1):
    the mixing mask between the path and the first pose, plus bias, harmonic and random walk, against
    `ReferenceAugmenter.extend` with the paper's amplitudes."""
    aug, base = _augmenter()
    start = aug.start
    frames, i = aug.extend(base), 37
    walk_i = aug.components["walk"][:, i - 1]

    def score(position):
        return _number((position * torch.arange(1, 4, dtype=torch.float64)).sum())

    def frame(mask, index, two_pi=2 * math.pi, phase=True, walk=True, bias=True):
        mixed = torch.where(mask[:, :3], base[:, i - 1, :3], start[:, :3])
        sine = aug.amplitude[:, :3] * torch.sin(two_pi * aug.cycles_per_step[:, :3] * index
                                                + (aug.phase[:, :3] if phase else 0.0))
        return score(mixed + (aug.bias[:, :3] if bias else 0.0) + sine + (walk_i[:, :3] if walk else 0.0))

    wrong = {"The mask is the other way round: M_d = 1 follows the path, M_d = 0 holds the first pose.":
                 frame(~aug.mask, i),
             "The mixing mask is missing: where M_d = 0 the base is the first pose T_t.":
                 frame(torch.ones_like(aug.mask), i),
             "The sine's step index counts from 1 for the first frame (i, not i - 1).": frame(aug.mask, i - 1),
             "The sine's argument is 2 pi f i + phi: aug.cycles_per_step counts cycles, so multiply by 2 pi.":
                 frame(aug.mask, i, two_pi=1.0),
             "Each sample's harmonic has its own phase phi (aug.phase): sin(2 pi f i + phi).":
                 frame(aug.mask, i, phase=False),
             "Add the random walk: walk_i is the walk's value at this frame.": frame(aug.mask, i, walk=False),
             "Add the constant bias b (aug.bias), drawn once per sample.": frame(aug.mask, i, bias=False)}
    return _verdict("augmented_position", fn, lambda f: score(f(aug, base[:, i - 1], i, walk_i)),
                    score(frames[:, i - 1, :3]), wrong)


# ------------------------------------------------------------------ notebook 04: a policy step (eq. 5), the Jacobian step (eq. 4)
@graded
def check_policy_action(fn) -> bool:
    """fn(policy, obs (B, 24), h (B, L, H), a_prev (B, 9), references (B, T, 6), i) -> the action a (B, 9) mm/s of
    eq. (5) at rollout step i, with references[:, k] = T*_{t+1+k} as in `bptt.Window`: the policy reads the last
    layer's state and the look-ahead window references[:, i : i + N_r]; against `Policy.act` (what `bptt.rollout`
    and `PolicyController` run) on a small float64 policy."""
    pol, sur, win, _ = _rollout_setup(seed=5)
    g = torch.Generator().manual_seed(11)
    h = torch.randn(2, sur.state_layers, sur.config.hidden, generator=g, dtype=torch.float64)
    obs, a_prev, refs, i = win.obs[:, -1], win.actions[:, -1] * 3, win.references, 2
    n_r = pol.config.lookahead

    def score(a):
        return _number((a * torch.arange(1, 10, dtype=torch.float64)).sum())

    def variant(state=-1, shift=0, incremental=True, constrain=True, batch_axis=False):
        state_h = h[state] if batch_axis else h[:, state]  # batch_axis: indexes the batch (B = layers = 2 here)
        delta = pol(obs, state_h, a_prev, refs[:, i + shift: i + shift + n_r])
        a = a_prev + delta if incremental else delta
        return score(constrain_action(a) if constrain else a)

    with torch.no_grad():
        reference = score(pol.act(obs, h[:, -1], a_prev, refs[:, i:i + n_r]))
        wrong = {"The policy outputs a change: a_t = a_{t-1} + Delta a, then the constraint.": variant(incremental=False),
                 "The action constraint is missing: a_{t-1} + Delta a can leave it (zero mean per group, |a| <= 4 pi).":
                     variant(constrain=False),
                 "The policy reads the last layer's state, h[:, -1] (h is (B, layers, hidden)).": variant(state=0),
                 "h[-1] indexes the batch: it is the last window's state in every layer. h is (B, layers, hidden), "
                 "batch first (torch.nn.GRU puts the layers first), so every window's top layer is h[:, -1].":
                     variant(batch_axis=True),
                 "The look-ahead window at step i starts at references[:, i] (T*_{t+i+1}), not one frame later.":
                     variant(shift=1)}

    def on_error(exc):
        if isinstance(exc, RuntimeError) and ("mat1 and mat2" in str(exc) or "size of tensor" in str(exc)):
            return (f"The policy's input layer takes exactly N_r = policy.config.lookahead = {n_r} reference frames: "
                    "references[:, i : i + N_r]")
        return None

    return _verdict("policy_action", fn, lambda f: score(_shaped(f(pol, obs, h, a_prev, refs, i), a_prev.shape)),
                    reference, wrong, on_error=on_error)


def reference_training_step(policy, surrogate, window, n_steps, weights, optimiser, grad_clip, zero=True,
                            clip=True, sign=1.0, step=True, after=False) -> float:
    """One iteration of `train_policy.train`'s update (eq. 10): zero the gradients, J by the rollout, backward,
    clip the gradient norm, step; J. The knobs give the typical mistakes (no zeroing: gradients accumulate; no
    clipping; ascent; no step; J of a new rollout after the step returned)."""
    if zero:
        optimiser.zero_grad()
    objective = bptt.rollout(policy, surrogate, window, n_steps, weights).objective
    (sign * objective).backward()
    if clip:
        torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
    if step:
        optimiser.step()
    if after:
        with torch.no_grad():
            objective = bptt.rollout(policy, surrogate, window, n_steps, weights).objective
    return float(objective.detach())


@graded
def check_training_step(fn) -> bool:
    """fn(policy, surrogate, window, n_steps, weights, optimiser, grad_clip) -> J (float or scalar tensor): one
    training iteration through the frozen surrogate, called twice on a small float64 policy with Adam, against
    `reference_training_step`: the weights after both calls and the two returned objectives. The surrogate is
    handed over with its gradients switched on, as a freshly loaded one is: the answer must freeze it."""
    def setup():
        pol, sur, win, n = _rollout_setup(seed=7)
        sur.requires_grad_(True)  # as loaded: the answer freezes it
        return pol, sur, win, n, torch.optim.Adam(pol.parameters(), lr=1e-2)

    w, clip = bptt.CostWeights(discount=0.9), 0.05  # a clip small enough to act on both steps
    probe = torch.Generator().manual_seed(13)
    directions = None

    def score(pol, objectives):  # one number that a wrong weight or a wrong objective changes
        nonlocal directions
        flat = torch.cat([q.detach().flatten() for q in pol.parameters()])
        if directions is None:
            directions = torch.randn(flat.shape, generator=probe, dtype=flat.dtype)
        return _number(flat @ directions) + sum(_number(j) for j in objectives)

    def variant(**knobs):
        pol, sur, win, n, opt = setup()
        bptt.frozen(sur)
        return score(pol, [reference_training_step(pol, sur, win, n, w, opt, clip, **knobs) for _ in range(2)])

    frozen_hint = ("the surrogate collected gradients: freeze it (bptt.frozen(surrogate)) before the rollout, so "
                   "that only the policy's weights mu are trained")

    def run(f):
        pol, sur, win, n, opt = setup()
        out = score(pol, [f(pol, sur, win, n, w, opt, clip) for _ in range(2)])
        if any(q.grad is not None for q in sur.parameters()):
            raise NotYet(frozen_hint)
        return out

    reference, still = variant(), variant(step=False)
    wrong = {"The gradients accumulate from call to call: zero them (optimiser.zero_grad()) before backward().":
                 variant(zero=False),
             "The gradient norm is not clipped before the step: torch.nn.utils.clip_grad_norm_(policy.parameters(), "
             "grad_clip) after backward(), before optimiser.step() (clipping after the step changes nothing).":
                 variant(clip=False),
             "The step went uphill: backward() of J itself, so that Adam descends it.": variant(sign=-1.0),
             "The weights did not move: zero the gradients, J.backward(), then optimiser.step(), in that order.":
                 still,
             "The weights are right, but the J returned is a new rollout's after the step: return the J that was "
             "descended.": variant(after=True)}

    def on_error(exc):
        if isinstance(exc, RuntimeError) and "does not require grad" in str(exc):
            return "J has no graph: compute it without torch.no_grad() (or .item()) before calling backward()"
        return None

    return _verdict("training_step", fn, run, reference, wrong, rtol=1e-9, on_error=on_error)


@graded
def check_dls_step(fn) -> bool:
    """fn(J (B, 6, 9), v (B, 6), w_rotation_mm_per_rad, damping) -> motor velocities (B, 9) mm/s: the weighted
    damped least squares of eq. (4), then the action constraint, against `jacobian.damped_least_squares` (what
    `JacobianController` runs), on the Jacobians of random motor lengths."""
    g = torch.Generator().manual_seed(4)
    j = JacobianController(JacobianConfig()).jacobian(torch.randn(3, 9, generator=g, dtype=torch.float64) * 3)
    v = torch.randn(3, 6, generator=g, dtype=torch.float64) * torch.tensor([20.0] * 3 + [0.3] * 3, dtype=torch.float64)
    w_r, damping = 50.0, 0.3

    def diag(w):
        return torch.tensor([1.0] * 3 + [w] * 3, dtype=torch.float64)

    def score(a):  # one number that any wrong component changes
        return _number((a * torch.arange(1, 10, dtype=torch.float64)).sum())

    reference = score(constrain_action(damped_least_squares(j, v, diag(w_r**2), damping**2)))
    jtw = j.transpose(-1, -2) * diag(w_r**2)
    absolute = torch.linalg.solve(jtw @ j + damping**2 * torch.eye(9, dtype=torch.float64), jtw @ v[..., None])[..., 0]
    wrong = {"The action constraint is missing (zero mean per group of three, then |a| <= 4 pi mm/s).":
                 score(damped_least_squares(j, v, diag(w_r**2), damping**2)),
             "The sign is flipped: the motors move along the pose error v, J a = v, not against it.":
                 score(constrain_action(damped_least_squares(j, -v, diag(w_r**2), damping**2))),
             "The least squares are weighted: W = diag(1, 1, 1, w_R^2, w_R^2, w_R^2) weighs the rotation rows "
             "(mm against rad).": score(constrain_action(damped_least_squares(j, v, diag(1.0), damping**2))),
             "W's rotation rows are w_R squared: the rotation error is scaled by w_R before squaring.":
                 score(constrain_action(damped_least_squares(j, v, diag(w_r), damping**2))),
             "The damping is relative: mu^2 = damping^2 trace(J^T W J) / 9, not damping^2.":
                 score(constrain_action(absolute))}
    return _verdict("dls_step", fn, lambda f: score(f(j, v, w_r, damping)), reference, wrong)
