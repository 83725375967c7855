"""The train commands' options come from the configuration dataclasses: every field an option with its comment and
default, each value checked by the dataclass, and what is given reaches the configuration unchanged otherwise."""
import argparse
import dataclasses

import pytest

from tdcr_lite import config_options
from tdcr_lite.cli import build_parser
from tdcr_lite.paper import config
from tdcr_lite.train_policy import PolicyTrainConfig
from tdcr_lite.train_surrogate import SurrogateTrainConfig


def leaves(cfg, prefix=""):
    """Dotted paths of every non-dataclass field of cfg, nested ones included."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        yield from leaves(value, prefix + f.name + ".") if dataclasses.is_dataclass(value) else [prefix + f.name]


def subcommand(name: str) -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


@pytest.mark.parametrize("command, cfg", [("train-policy", config.SHIPPED["augmented"].train),
                                          ("train-surrogate", config.SURROGATE_TRAIN)])
def test_every_field_is_an_option_with_its_comment_and_default(command, cfg):
    options = {a.dest.removeprefix("field:"): a for a in subcommand(command)._actions if a.dest.startswith("field:")}
    assert set(options) == set(leaves(cfg))
    for path, action in options.items():
        value = cfg
        for part in path.split("."):
            value = getattr(value, part)
        assert f"(default: {value!r})" in action.help, path
        assert not action.help.startswith("default:"), f"{path}: the field has no comment to show"


def test_comments_continue_over_lines():
    comments = config_options.field_comments(PolicyTrainConfig)
    assert comments["reference"].startswith("the base path: the measured future poses")
    assert comments["reference"].endswith('"Dataset Ref" baseline)')
    assert comments["horizon_steps"] == "N_p, the paper's rollout horizon, steps"


def test_given_options_reach_the_configuration_nested_ones_included():
    args = subcommand("train-policy").parse_args(["--lr", "0.01", "--no-augment", "--augmentation.bias-mm", "5",
                                                  "--horizon", "7"])
    given = config_options.changes(args)
    assert given == {"lr": 0.01, "augment": False, "augmentation.bias_mm": 5.0, "horizon_steps": 7}
    assert config_options.flags(args, {"horizon_steps": "horizon"}) == ["--lr", "--augment", "--augmentation.bias-mm",
                                                                         "--horizon"]
    base = config.SHIPPED["augmented"].train
    cfg = config_options.applied(base, given)
    assert (cfg.lr, cfg.augment, cfg.augmentation.bias_mm, cfg.horizon_steps) == (0.01, False, 5.0, 7)
    assert dataclasses.replace(cfg, lr=base.lr, augment=True, horizon_steps=base.horizon_steps,
                               augmentation=base.augmentation) == base  # nothing else moved
    assert config_options.changes(subcommand("train-policy").parse_args([])) == {}


@pytest.mark.parametrize("argv, message", [
    (["--batch-size", "2.5"], "argument --batch-size: expected an integer >= 1, got '2.5'"),
    (["--reference", "bogus"], "argument --reference: expected one of ('measured', 'commanded'), got 'bogus'"),
    (["--augmentation.mask-probability", "2"], "argument --augmentation.mask-probability: must be in [0, 1], got '2'"),
    (["--lr", "0"], "argument --lr: expected a number > 0, got '0'"),
])
def test_a_bad_value_gets_the_dataclass_message_under_its_option(argv, message, capsys):
    with pytest.raises(SystemExit):
        subcommand("train-policy").parse_args(argv)
    assert message in capsys.readouterr().err


def test_the_surrogate_training_configuration_checks_its_fields():
    with pytest.raises(ValueError, match=r"SurrogateTrainConfig.rollout_steps: expected an integer >= 1, got 0"):
        SurrogateTrainConfig(rollout_steps=0)
    with pytest.raises(ValueError, match=r"SurrogateTrainConfig.weight_rotation: expected a finite number >= 0"):
        SurrogateTrainConfig(weight_rotation=float("nan"))


def test_a_policy_whose_state_size_is_not_its_surrogates_is_refused_not_patched():
    from tdcr_lite.paper import artefacts, training

    spec = config.SHIPPED["augmented"]
    wrong = dataclasses.replace(spec.policy, state_dim=spec.policy.state_dim + 1)
    with pytest.raises(ValueError, match=r"x: PolicyConfig.state_dim is 129, but its surrogate .* hidden width of 128"):
        training.prepared({"x": (artefacts.CHECKPOINTS["augmented"], wrong, spec.train)})
