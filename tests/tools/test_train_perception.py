"""The training commands' flags are built from the config dataclasses, and `ecl train
all` sets config fields by name."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from ecl_agent.concept_recipe_paper import PaperConfig
from ecl_agent.concept_recipe_propagated import PropagatedConfig
from ecl_agent.depth import DepthConfig
from ecl_agent.proposals import ProposalConfig
from tools import train, train_depth, train_perception
from tools.config_flags import flag


def parser(add) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    add(p)
    return p


def test_every_config_field_is_a_flag_whose_help_states_its_default():
    for add, classes in ((train_perception.add_proposals_arguments, [ProposalConfig]),
                         (train_perception.add_concepts_arguments,
                          [PaperConfig, PropagatedConfig])):
        helps = {a.option_strings[0]: a.help for a in parser(add)._actions if a.option_strings}
        for cls in classes:
            for f in dataclasses.fields(cls):
                assert flag(f.name) in helps, (cls.__name__, f.name)
                assert f.metadata["help"] in helps[flag(f.name)]
                assert str(getattr(cls(), f.name)) in helps[flag(f.name)]


def test_no_flags_give_each_recipes_own_defaults():
    p = parser(train_perception.add_concepts_arguments)
    base = ["--data", "D", "--out", "O", "--proposals-dir", "P"]
    assert train_perception.recipe_config(p.parse_args(base)) == PaperConfig()
    prop = p.parse_args(base + ["--recipe", "propagated"])
    assert train_perception.recipe_config(prop) == PropagatedConfig()
    given = p.parse_args(base + ["--recipe", "propagated", "--steps", "7", "--balance", "1"])
    assert train_perception.recipe_config(given) == PropagatedConfig(steps=7, balance=1.0)
    p = parser(train_perception.add_proposals_arguments)
    args = p.parse_args(["--data", "D", "--out", "O", "--max-frames", "9"])
    assert train_perception.config_of(ProposalConfig, args) == ProposalConfig(max_frames=9)


def test_a_setting_of_the_other_recipe_is_refused_by_name():
    p = parser(train_perception.add_concepts_arguments)
    args = p.parse_args(["--data", "D", "--out", "O", "--proposals-dir", "P",
                         "--self-train", "2", "--stride", "3"])
    with pytest.raises(SystemExit, match="--self-train, --stride: not a setting of the paper"):
        train_perception.recipe_config(args)


def test_depth_flags_default_to_the_depth_config():
    args = parser(train_depth.add_arguments).parse_args(["--data", "D", "--out", "O"])
    d = DepthConfig()
    assert (args.steps, args.batch_size, args.pair_window, args.seed) == \
        (d.steps, d.batch_size, d.pair_window, d.seed)


@pytest.mark.parametrize("budget", sorted(train.BUDGETS))
def test_train_all_sets_config_fields_by_name_and_every_argv_parses(tmp_path, budget):
    steps = train.budget_steps(budget, 1.0)
    plan = {name: (module, argv) for name, module, argv, _ in
            train._plan(tmp_path / "data", tmp_path / "models", steps)}
    assert ("concepts_paper" in plan) == (budget == "paper")
    modules = train._modules()
    for name, (module, argv) in plan.items():
        args = parser(modules[module][1]).parse_args(argv)
        if name in steps:
            assert args.steps == steps[name], name
    concepts = parser(modules["concepts"][1]).parse_args(plan["concepts"][1])
    assert concepts.recipe == "propagated" and concepts.depth_dir.endswith("depth")
    config = train_perception.recipe_config(concepts)
    assert config == dataclasses.replace(PropagatedConfig(), steps=steps["concepts"])
    assert parser(modules["encoder"][1]).parse_args(plan["encoder"][1]).words == 1.0


def test_train_all_overrides_only_the_budget_and_the_encoders_words():
    settings = train.module_settings({"encoder": 3, "concepts": 4})
    assert settings == {"encoder": {"steps": 3, "words": 1.0}, "concepts": {"steps": 4}}
