"""The course's exercise checkers: each accepts the reference solution kept beside the notebooks, rejects the
typical wrong answers with the hint for that mistake, and says an unfilled stub is not implemented yet."""
import importlib.util
from pathlib import Path

import pytest
import torch

from tdcr_lite import bptt
from tdcr_lite.actions import constrain_action
from tdcr_lite.course import exercises as ex

SOLUTIONS = Path(__file__).resolve().parents[1] / "notebooks" / "solutions"


def solution(name):
    spec = importlib.util.spec_from_file_location(name, SOLUTIONS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, name)


def test_the_solutions_switch_loads_the_reference_solution(monkeypatch):
    def rollout_objective(*args):
        raise NotImplementedError

    monkeypatch.delenv(ex.SOLUTIONS_ENV, raising=False)
    assert ex.solution_or(rollout_objective) is rollout_objective
    monkeypatch.setenv(ex.SOLUTIONS_ENV, "1")
    monkeypatch.chdir(SOLUTIONS.parent)
    assert ex.solution_or(rollout_objective).__module__ != rollout_objective.__module__


def _rollout(scale=None, first_exponent=0, shift=0):
    def rollout_objective(policy, surrogate, window, n_steps, weights):
        return ex.stepwise_objective(policy, surrogate, window, n_steps, weights, scale, first_exponent, shift)
    return rollout_objective


def _dls(square=True, constrain=True, relative=True):
    def dls_step(jac, v, w_r, damping):
        w = torch.tensor([1.0] * 3 + [w_r**2 if square else w_r] * 3, dtype=jac.dtype)
        jtw = jac.transpose(-1, -2) * w
        jtwj = jtw @ jac
        mu2 = damping**2 * (jtwj.diagonal(dim1=-2, dim2=-1).sum(-1) / 9 if relative else torch.ones(len(jac)))
        a = torch.linalg.solve(jtwj + mu2[:, None, None] * torch.eye(9, dtype=jac.dtype), jtw @ v[..., None])[..., 0]
        return constrain_action(a) if constrain else a
    return dls_step


def _step(residual=True, scaled=True, new_state=True):
    def surrogate_step(surrogate, h, obs, action):
        h_next = surrogate.core(h, obs, action)
        change = surrogate.head((h_next if new_state else h)[:, -1]) * (surrogate.delta_std if scaled else 1.0)
        return h_next, (obs if residual else 0.0) + change
    return surrogate_step


def _constraint(per_group=True, rescale=True, centre=True):
    def action_constraint(a, limit):
        x = a
        if centre:
            x = ((x.unflatten(-1, (3, 3)) - x.unflatten(-1, (3, 3)).mean(-1, keepdim=True)).flatten(-2) if per_group
                 else x - x.mean(-1, keepdim=True))
        return x / torch.clamp(x.abs().amax(-1, keepdim=True) / limit, min=1.0) if rescale else x.clamp(-limit, limit)
    return action_constraint


def _frame(invert=False, no_mask=False, index_shift=0):
    def augmented_position(aug, base_i, i, walk_i):
        mask = torch.ones_like(aug.mask) if no_mask else (~aug.mask if invert else aug.mask)
        mixed = torch.where(mask[:, :3], base_i[:, :3], aug.start[:, :3])
        k = i + index_shift
        return mixed + aug.bias[:, :3] + aug.amplitude[:, :3] * torch.sin(
            2 * torch.pi * aug.cycles_per_step[:, :3] * k + aug.phase[:, :3]) + walk_i[:, :3]
    return augmented_position


def _loss(teacher_forced=False, shift=0, weighted=True):
    def surrogate_loss(surrogate, obs, act, warmup, weights):
        with torch.no_grad():
            h = surrogate.filter(obs[:, : warmup - 1], act[:, : warmup - 1])
        o, preds = obs[:, warmup - 1], []
        for k in range(act.shape[1] - warmup + 1):
            h, o = surrogate.step(h, obs[:, warmup - 1 + k] if teacher_forced else o, act[:, warmup - 1 + k])
            preds.append(o)
        target = obs[:, warmup - shift: obs.shape[1] - shift]
        return ((torch.stack(preds, 1) - target) ** 2 * (weights if weighted else 1.0)).sum(-1).mean()
    return surrogate_loss


def _difference(one_sided=False, halve=True, along=True):
    def central_difference(objective, theta, direction, eps):
        d = direction if along else torch.ones_like(theta)
        low = objective(theta) if one_sided else objective(theta - eps * d)
        return (objective(theta + eps * d) - low) / ((1 if one_sided or not halve else 2) * eps)
    return central_difference


def _servo(closed=True, per_second=True, next_point=True):
    def follow_path(robot, path_mm):
        path, dt = torch.as_tensor(path_mm, dtype=torch.float64), robot.params.dt_s
        measured, tips = robot.last_observation[:, :9], []
        for t in range(len(path) - 1):
            goal = path[t + 1] if next_point else path[t]
            move = goal - (measured if closed else path[t])
            measured = robot.step((move / dt if per_second else move).expand(measured.shape))[:, :9]
            tips.append(robot.true_pose()[:, :3])
        return torch.stack(tips, 1)
    return follow_path


def _mask(invert=False, first_frame=False, rz=False):
    def masked_base(aug, base):
        mask = ~aug.mask if invert else aug.mask
        first = base[:, 0] if first_frame else aug.start
        dims = 6 if rz else 5
        if rz:
            mask = torch.cat([mask, torch.zeros_like(mask[:, :1])], -1)
        out = base.clone()
        out[..., :dims] = torch.where(mask[:, None], base[..., :dims], first[:, None, :dims])
        return out
    return masked_base


def _policy_step(incremental=True, constrain=True, layer=-1, shift=0):
    def policy_action(policy, obs, h, a_prev, references, i):
        n_r = policy.config.lookahead
        delta = policy(obs, h[:, layer], a_prev, references[:, i + shift:i + shift + n_r])
        a = a_prev + delta if incremental else delta
        return constrain_action(a) if constrain else a
    return policy_action


@pytest.mark.parametrize("check, name, wrong", [
    (ex.check_follow_path, "follow_path",
     [(_servo(closed=False), "measured motor lengths"), (_servo(per_second=False), "velocity"),
      (_servo(next_point=False), "next planned point")]),
    (ex.check_masked_base, "masked_base",
     [(_mask(invert=True), "other way round"), (_mask(first_frame=True), "aug.start"), (_mask(rz=True), "rz always")]),
    (ex.check_policy_action, "policy_action",
     [(_policy_step(incremental=False), "outputs a change"), (_policy_step(constrain=False), "constraint is missing"),
      (_policy_step(layer=0), "last layer"), (_policy_step(shift=1), "look-ahead window")]),
    (ex.check_surrogate_loss, "surrogate_loss",
     [(_loss(teacher_forced=True), "Feed the prediction back"), (_loss(shift=1), "one step off"),
      (_loss(weighted=False), "Weigh each")]),
    (ex.check_central_difference, "central_difference",
     [(_difference(one_sided=True), "one-sided"), (_difference(halve=False), "2 eps"),
      (_difference(along=False), "along the direction")]),
    (ex.check_augmented_position, "augmented_position",
     [(_frame(invert=True), "other way round"), (_frame(no_mask=True), "mask is missing"),
      (_frame(index_shift=-1), "counts from 1")]),
    (ex.check_action_constraint, "action_constraint",
     [(_constraint(per_group=False), "own mean"), (_constraint(rescale=False), "uniformly"),
      (_constraint(centre=False), "Centre each group")]),
    (ex.check_surrogate_step, "surrogate_step",
     [(_step(residual=False), "residual"), (_step(scaled=False), "delta_std"), (_step(new_state=False), "h_{t+1}")]),
    (ex.check_rollout_objective, "rollout_objective",
     [(_rollout(scale=1.0), "1/N_p"), (_rollout(first_exponent=1), "exponent starts at 0"), (_rollout(shift=1), "one step off")]),
    (ex.check_dls_step, "dls_step",
     [(_dls(constrain=False), "constraint is missing"), (_dls(square=False), "w_R squared"), (_dls(relative=False), "relative")]),
])
def test_each_checker_accepts_the_solution_and_names_each_typical_mistake(check, name, wrong, capsys):
    assert check(solution(name)) is True
    assert capsys.readouterr().out.strip() == f"{name}: correct"
    for answer, hint in wrong:
        assert check(answer) is False
        out = capsys.readouterr().out.strip()
        assert out.startswith(f"{name}: not yet") and hint in out, out

    def stub(*args):
        raise NotImplementedError

    assert check(stub) is False
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "not implemented yet" in out
    assert check(lambda *args: _scaled(solution(name)(*args))) is False  # an unrecognised mistake: the values
    assert "expected" in capsys.readouterr().out


def _scaled(out):
    return tuple(1.5 * x for x in out) if isinstance(out, tuple) else 1.5 * out


def test_the_rollout_solution_is_the_package_objective_to_rounding():
    pol, sur, win, n = ex._rollout_setup(seed=3)
    w = bptt.CostWeights(discount=0.95)
    with torch.no_grad():
        assert float(solution("rollout_objective")(pol, sur, win, n, w)) == pytest.approx(
            float(bptt.rollout(pol, sur, win, n, w).objective), rel=1e-12)


def test_an_answer_of_the_wrong_shape_is_named_as_such(capsys):
    def follow_path(robot, path_mm):  # the tips with the starting pose included: T + 1 rows
        tips = solution("follow_path")(robot, path_mm)
        return torch.cat([tips[:, :1], tips], 1)

    assert ex.check_follow_path(follow_path) is False
    out = capsys.readouterr().out.strip()
    assert out.startswith("follow_path: not yet: expected a result of shape (2, 50, 3)") and "(2, 51, 3)" in out
