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


@pytest.fixture(autouse=True)
def as_a_student(monkeypatch):
    """The checkers as a student meets them: a wrong answer prints its hint and returns False (with the suite's
    TDCR_SOLUTIONS=1 it would raise, `exercises.graded`)."""
    monkeypatch.setenv(ex.SOLUTIONS_ENV, "0")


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


def _rollout(scale=None, first_exponent=0, shift=0, raw_delta=False, detach_state=False, no_grad=False, item=False):
    def rollout_objective(policy, surrogate, window, n_steps, weights):
        with torch.set_grad_enabled(not no_grad):
            j = ex.stepwise_objective(policy, surrogate, window, n_steps, weights, scale, first_exponent, shift,
                                      raw_delta, detach_state)
        return j.item() if item else j
    return rollout_objective


def _dls(square=True, constrain=True, relative=True, sign=1.0, weighted=True):
    def dls_step(jac, v, w_r, damping):
        v = sign * v
        w = torch.tensor([1.0] * 3 + [(w_r**2 if square else w_r) if weighted else 1.0] * 3, dtype=jac.dtype)
        jtw = jac.transpose(-1, -2) * w
        jtwj = jtw @ jac
        mu2 = damping**2 * (jtwj.diagonal(dim1=-2, dim2=-1).sum(-1) / 9 if relative else torch.ones(len(jac)))
        a = torch.linalg.solve(jtwj + mu2[:, None, None] * torch.eye(9, dtype=jac.dtype), jtw @ v[..., None])[..., 0]
        return constrain_action(a) if constrain else a
    return dls_step


def _step(residual=True, scaled=True, new_state=True, detach=False, no_grad=False):
    def surrogate_step(surrogate, h, obs, action):
        with torch.set_grad_enabled(not no_grad):
            h_next = surrogate.core(h, obs, action)
            change = surrogate.head((h_next if new_state else h)[:, -1]) * (surrogate.delta_std if scaled else 1.0)
            o_next = (obs if residual else 0.0) + change
        return (h_next.detach(), o_next.detach()) if detach else (h_next, o_next)
    return surrogate_step


def _constraint(per_group=True, rescale=True, centre=True, axis=-1, rescale_first=False):
    def scaled(x):
        return x / torch.clamp(x.abs().amax(-1, keepdim=True) / limit_[0], min=1.0)

    def centred(x):
        view = x.unflatten(-1, (3, 3))
        return (view - view.mean(axis, keepdim=True)).flatten(-2) if per_group else x - x.mean(-1, keepdim=True)

    limit_ = [None]

    def action_constraint(a, limit):
        limit_[0] = limit
        if rescale_first:
            return centred(scaled(a))
        x = centred(a) if centre else a
        return scaled(x) if rescale else x.clamp(-limit, limit)
    return action_constraint


def _frame(invert=False, no_mask=False, index_shift=0, two_pi=True, phase=True, walk=True):
    def augmented_position(aug, base_i, i, walk_i):
        mask = torch.ones_like(aug.mask) if no_mask else (~aug.mask if invert else aug.mask)
        mixed = torch.where(mask[:, :3], base_i[:, :3], aug.start[:, :3])
        k = i + index_shift
        return mixed + aug.bias[:, :3] + aug.amplitude[:, :3] * torch.sin(
            (2 * torch.pi if two_pi else 1.0) * aug.cycles_per_step[:, :3] * k
            + (aug.phase[:, :3] if phase else 0.0)) + (walk_i[:, :3] if walk else 0.0)
    return augmented_position


def _loss(teacher_forced=False, shift=0, weighted=True, detach=False, no_grad=False, item=False,
          warmup_gradient=False):
    def surrogate_loss(surrogate, obs, act, warmup, weights):
        with torch.set_grad_enabled(warmup_gradient):
            h = surrogate.filter(obs[:, : warmup - 1], act[:, : warmup - 1])
        with torch.set_grad_enabled(not no_grad):
            o, preds = obs[:, warmup - 1], []
            for k in range(act.shape[1] - warmup + 1):
                h, o = surrogate.step(h, obs[:, warmup - 1 + k] if teacher_forced else o, act[:, warmup - 1 + k])
                if detach:
                    h, o = h.detach(), o.detach().requires_grad_(o.requires_grad)
                preds.append(o)
            target = obs[:, warmup - shift: obs.shape[1] - shift]
            loss = ((torch.stack(preds, 1) - target) ** 2 * (weights if weighted else 1.0)).sum(-1).mean()
        return loss.item() if item else loss
    return surrogate_loss


def _difference(one_sided=False, halve=True, along=True):
    def central_difference(objective, theta, direction, eps):
        d = direction if along else torch.ones_like(theta)
        low = objective(theta) if one_sided else objective(theta - eps * d)
        return (objective(theta + eps * d) - low) / ((1 if one_sided or not halve else 2) * eps)
    return central_difference


def _servo(closed=True, per_second=True, next_point=True, sign=1.0, record="after"):
    def follow_path(robot, path_mm):
        path, dt = torch.as_tensor(path_mm, dtype=torch.float64), robot.params.dt_s
        measured, tips = robot.last_observation[:, :9], []
        for t in range(len(path) - 1):
            if record == "before":
                tips.append(robot.true_pose()[:, :3])
            goal = path[t + 1] if next_point else path[t]
            move = sign * (goal - (measured if closed else path[t]))
            obs = robot.step((move / dt if per_second else move).expand(measured.shape))
            measured = obs[:, :9]
            if record == "after":
                tips.append(robot.true_pose()[:, :3])
            elif record == "mocap":
                tips.append(obs[:, 18:21])
        return torch.stack(tips, 1)
    return follow_path


def _mask(invert=False, first_frame=False, rz=False, in_place=False):
    def masked_base(aug, base):
        if in_place:
            base[..., :5] = torch.where(aug.mask[:, None], base[..., :5], aug.start[:, None, :5])
            return base
        mask = ~aug.mask if invert else aug.mask
        first = base[:, 0] if first_frame else aug.start
        dims = 6 if rz else 5
        if rz:
            mask = torch.cat([mask, torch.zeros_like(mask[:, :1])], -1)
        out = base.clone()
        out[..., :dims] = torch.where(mask[:, None], base[..., :dims], first[:, None, :dims])
        return out
    return masked_base


def _walk(mask=True, invert=False, signed=True, swapped=False, accumulate=True, from_before=True, in_place=False):
    def random_walk(uniform, p_step, step_scale, walk_before):
        jump_draw, size_draw = (uniform[:, 1], uniform[:, 0]) if swapped else (uniform[:, 0], uniform[:, 1])
        jumps = (jump_draw >= p_step if invert else jump_draw < p_step) if mask else torch.ones_like(jump_draw) > 0
        sizes = (2 * size_draw - 1) * step_scale if signed else size_draw * step_scale
        moves = jumps * sizes
        walk = (walk_before[None] if from_before else 0.0) + (torch.cumsum(moves, 0) if accumulate else moves)
        if in_place:
            uniform.zero_()
        return walk.transpose(0, 1)
    return random_walk


def _policy_step(incremental=True, constrain=True, layer=-1, shift=0, batch_index=False):
    def policy_action(policy, obs, h, a_prev, references, i):
        n_r = policy.config.lookahead
        state = h[layer] if batch_index else h[:, layer]  # batch_index: the layers-first reading of torch.nn.GRU
        delta = policy(obs, state, a_prev, references[:, i + shift:i + shift + n_r])
        a = a_prev + delta if incremental else delta
        return constrain_action(a) if constrain else a
    return policy_action


def _train_step(freeze=True, zero=True, clip="before", sign=1.0, no_grad=False, returned="before", as_tensor=False):
    def training_step(policy, surrogate, window, n_steps, weights, optimiser, grad_clip):
        if freeze:
            surrogate.requires_grad_(False)  # freezing written by hand: as good as bptt.frozen
        if zero:
            optimiser.zero_grad()
        with torch.set_grad_enabled(not no_grad):
            objective = bptt.rollout(policy, surrogate, window, n_steps, weights).objective
        (sign * objective).backward()
        if clip == "before":
            torch.nn.utils.clip_grad_norm_(list(policy.parameters()), grad_clip)
        optimiser.step()
        if clip == "after":
            torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
        if returned == "after":
            objective = bptt.rollout(policy, surrogate, window, n_steps, weights).objective
        return objective if as_tensor else objective.item()
    return training_step


def _paths(through=True, discount=True, shifted=False, normalised=True, first_jacobian=False, extra=False):
    def two_step_gradient(dl, jac_x, jac_mu, lam):
        lam = lam if discount else 1.0
        state = jac_x[0] if first_jacobian else jac_x[1]
        first, second = dl[0] @ jac_mu[0], dl[1] @ jac_mu[1] + (dl[1] @ state @ jac_mu[0] if through else 0.0)
        if extra:
            first = first + dl[0] @ jac_x[1] @ jac_mu[0]
        total = lam * first + second if shifted else first + lam * second
        return total / 2 if normalised else total
    return two_step_gradient


def _paths_by_loop(dl, jac_x, jac_mu, lam):  # eq. (10) for any N_p, walked back from each error
    n_steps, total = len(dl), 0.0
    for i in range(n_steps):
        u = dl[i] * lam ** i / n_steps
        for j in range(i, -1, -1):
            total = total + u @ jac_mu[j]
            u = u @ jac_x[j]
    return total


@pytest.mark.parametrize("check, name, wrong", [
    (ex.check_two_step_gradient, "two_step_gradient",
     [(_paths(through=False), "truncated BPTT"), (_paths(discount=False), "discount is missing"),
      (_paths(shifted=True), "wrong step"), (_paths(normalised=False), "1/N_p"),
      (_paths(first_jacobian=True), "dF_2/dx_1"), (_paths(extra=True), "directly only"),
      (lambda dl, jx, jm, lam: (dl[0] @ jm[0] + lam * (dl[1] @ jm[1] + jm[0] @ jx[1] @ dl[1])) / 2, "left to right")]),
    (ex.check_training_step, "training_step",
     [(_train_step(freeze=False), "collected gradients"), (_train_step(zero=False), "accumulate"),
      (_train_step(clip=None), "not clipped"), (_train_step(clip="after"), "not clipped"),
      (_train_step(sign=-1.0), "uphill"), (_train_step(no_grad=True), "J has no graph"),
      (_train_step(returned="after"), "descended")]),
    (ex.check_follow_path, "follow_path",
     [(_servo(closed=False), "measured motor lengths"), (_servo(per_second=False), "velocity"),
      (_servo(next_point=False), "command path[t + 1]"), (_servo(record="before"), "recorded before"),
      (_servo(record="mocap"), "true tip"), (_servo(sign=-1.0), "sign is flipped")]),
    (ex.check_masked_base, "masked_base",
     [(_mask(invert=True), "other way round"), (_mask(first_frame=True), "aug.start"), (_mask(rz=True), "rz always"),
      (_mask(in_place=True), "changed its input in place")]),
    (ex.check_policy_action, "policy_action",
     [(_policy_step(incremental=False), "outputs a change"), (_policy_step(constrain=False), "constraint is missing"),
      (_policy_step(layer=0), "last layer"), (_policy_step(shift=1), "look-ahead window"),
      (_policy_step(batch_index=True), "indexes the batch")]),
    (ex.check_surrogate_loss, "surrogate_loss",
     [(_loss(teacher_forced=True), "Feed the prediction back"), (_loss(shift=1), "one step off"),
      (_loss(weighted=False), "Weigh each"), (_loss(detach=True), "every predicted step"),
      (_loss(no_grad=True), "torch.no_grad()"), (_loss(item=True), ".item()")]),
    (ex.check_central_difference, "central_difference",
     [(_difference(one_sided=True), "one-sided"), (_difference(halve=False), "2 eps"),
      (_difference(along=False), "along the direction")]),
    (ex.check_random_walk, "random_walk",
     [(_walk(mask=False), "only with probability"), (_walk(invert=True), "other way round"),
      (_walk(signed=False), "(-A, A)"), (_walk(swapped=True), "not the other way round"),
      (_walk(accumulate=False), "adds up"), (_walk(from_before=False), "walk_before"),
      (_walk(in_place=True), "in place")]),
    (ex.check_augmented_position, "augmented_position",
     [(_frame(invert=True), "other way round"), (_frame(no_mask=True), "mask is missing"),
      (_frame(index_shift=-1), "counts from 1"), (_frame(two_pi=False), "2 pi"), (_frame(phase=False), "own phase"),
      (_frame(walk=False), "random walk")]),
    (ex.check_action_constraint, "action_constraint",
     [(_constraint(per_group=False), "own mean"), (_constraint(rescale=False), "uniformly"),
      (_constraint(centre=False), "Centre each group"), (_constraint(axis=-2), "consecutive"),
      (_constraint(rescale_first=True), "Centre first, then rescale")]),
    (ex.check_surrogate_step, "surrogate_step",
     [(_step(residual=False), "residual"), (_step(scaled=False), "delta_std"), (_step(new_state=False), "h_{t+1}"),
      (_step(detach=True), "no gradient reaches it"), (_step(no_grad=True), "torch.no_grad()")]),
    (ex.check_rollout_objective, "rollout_objective",
     [(_rollout(scale=1.0), "1/N_p"), (_rollout(first_exponent=1), "exponent starts at 0"), (_rollout(shift=1), "one step off"),
      (_rollout(detach_state=True), "truncated BPTT"), (_rollout(no_grad=True), "torch.no_grad()"),
      (_rollout(item=True), ".item()")]),
    (ex.check_dls_step, "dls_step",
     [(_dls(constrain=False), "constraint is missing"), (_dls(square=False), "w_R squared"), (_dls(relative=False), "relative"),
      (_dls(sign=-1.0), "sign is flipped"), (_dls(weighted=False), "weighted")]),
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


@pytest.mark.parametrize("check, answer", [
    (ex.check_rollout_objective, _rollout(raw_delta=True)),  # Delta a as eq. (5)'s output: the other reading
    (ex.check_surrogate_loss, _loss(warmup_gradient=True)),  # the warm-up with its gradient kept
    (ex.check_follow_path, _servo()),  # the solution written another way
    (ex.check_training_step, _train_step(as_tensor=True)),
    (ex.check_two_step_gradient, _paths_by_loop),  # the general sum over paths, at N_p = 2  # J returned as a tensor; the surrogate frozen by hand
])
def test_a_correct_alternative_passes(check, answer, capsys):
    assert check(answer) is True, capsys.readouterr().out
    assert "correct" in capsys.readouterr().out


def test_an_error_inside_the_answer_is_explained_with_its_line_and_a_hint_where_recognised(capsys):
    def policy_action(policy, obs, h, a_prev, references, i):  # one reference frame too many
        return policy.act(obs, h[:, -1], a_prev, references[:, i:i + policy.config.lookahead + 1])

    assert ex.check_policy_action(policy_action) is False
    out = capsys.readouterr().out.strip()
    assert out.startswith("policy_action: not yet: your function raised RuntimeError at line")
    assert "policy.config.lookahead + 1" in out and "exactly N_r" in out and out.count("\n") == 0

    def masked_base(aug, base):
        return base[..., :5] * aug.mask_typo

    assert ex.check_masked_base(masked_base) is False
    out = capsys.readouterr().out.strip()
    assert "raised AttributeError at line" in out and "mask_typo" in out


@pytest.mark.parametrize("state, frames", [("whole", 0), ("top", 1)])
def test_a_shape_error_in_the_rollout_s_policy_call_names_the_call(capsys, state, frames):
    """02's rollout needs the policy's call: the whole h (B, L, H) instead of its top layer, or one reference frame
    too many, raises inside the student's code; the checker says what the call takes."""
    def rollout_objective(policy, surrogate, window, n_steps, weights):
        h, obs, a_prev = bptt.warm_start(surrogate, window)
        total = 0.0
        for i in range(n_steps):
            ref = window.references[:, i:i + policy.config.lookahead + frames]
            a = policy.act(obs, h if state == "whole" else h[:, -1], a_prev, ref)
            h, obs = surrogate.step(h, obs, a)
            total = total + weights.discount ** i * bptt.step_cost(obs, window.references[:, i], a - a_prev, weights)
            a_prev = a
        return total.mean() / n_steps

    assert ex.check_rollout_objective(rollout_objective) is False
    out = capsys.readouterr().out.strip()
    assert out.startswith("rollout_objective: not yet: your function raised") and out.count("\n") == 0
    assert "policy.act(obs, h[:, -1], a_prev, ref)" in out and "(B, N_r, 6)" in out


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
