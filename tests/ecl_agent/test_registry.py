"""Agents by name: what each needs from a models directory."""

from __future__ import annotations

import pytest

from ecl_agent.registry import make_agent, require_models


def test_missing_models_are_named_before_anything_loads(tmp_path):
    require_models("expert", None)
    assert make_agent("expert").access == "privileged"
    with pytest.raises(ValueError, match="needs --models"):
        require_models("ecl", None)
    with pytest.raises(ValueError, match="unknown agent 'ecl2'"):
        make_agent("ecl2", tmp_path)
    (tmp_path / "parser").mkdir()
    require_models("ecl-oracle", tmp_path)  # the oracle needs the parser only
    with pytest.raises(FileNotFoundError, match="depth_supervised: missing"):
        require_models("ecl-depth", tmp_path)
    for sub in ("depth", "proposals"):
        (tmp_path / sub).mkdir()
    with pytest.raises(FileNotFoundError, match="concepts: missing"):
        require_models("ecl", tmp_path)


def test_the_map_obstacle_rule_follows_the_sigma_its_depth_feeds():
    """A learned perception whose depth gives the scale-disagreement sigma gets the lower
    floor ratio; the photometric or supervised head's sigma and the oracle keep 1.0."""
    from types import SimpleNamespace

    from ecl_agent.perception import OraclePerception
    from ecl_agent.registry import floor_ratio
    from ecl_agent.semantic_map import SCALES_FLOOR_RATIO, MapConfig
    scales = SimpleNamespace(depth_model=SimpleNamespace(sigma="scales"))
    head = SimpleNamespace(depth_model=SimpleNamespace(sigma="head"))
    assert floor_ratio(scales) == SCALES_FLOOR_RATIO < 1.0
    assert floor_ratio(head) == floor_ratio(OraclePerception()) == MapConfig.floor_ratio == 1.0


def test_the_paper_recipe_agent_loads_its_own_concepts_and_the_encoder_is_cited(tmp_path):
    """ecl-paper-recipe reads concepts_paper/, ecl reads concepts/; an object encoder in
    the models directory is one of the learned agents' modules (provenance names it)."""
    from ecl_agent.registry import model_dirs
    for sub in ("parser", "depth", "proposals", "concepts"):
        (tmp_path / sub).mkdir()
    require_models("ecl", tmp_path)
    with pytest.raises(FileNotFoundError, match="concepts_paper: missing"):
        require_models("ecl-paper-recipe", tmp_path)
    (tmp_path / "concepts_paper").mkdir()
    (tmp_path / "encoder").mkdir()
    assert set(model_dirs("ecl-paper-recipe", tmp_path)) == {
        "parser", "depth", "proposals", "concepts_paper", "encoder"}
    assert set(model_dirs("ecl", tmp_path)) == {"parser", "depth", "proposals", "concepts",
                                               "encoder"}
    assert set(model_dirs("ecl-oracle", tmp_path)) == {"parser"}


def test_the_geometric_tracker_agent_loads_its_own_concepts(tmp_path):
    """ecl-geometric reads concepts_geometric/ (the propagated recipe on tracked predicted
    proposals) and the self-supervised depth, and says what is missing by name."""
    from ecl_agent.registry import model_dirs
    for sub in ("parser", "depth", "proposals", "concepts"):
        (tmp_path / sub).mkdir()
    with pytest.raises(FileNotFoundError, match="concepts_geometric: missing"):
        require_models("ecl-geometric", tmp_path)
    (tmp_path / "concepts_geometric").mkdir()
    assert set(model_dirs("ecl-geometric", tmp_path)) == {
        "parser", "depth", "proposals", "concepts_geometric"}


def test_every_agent_says_what_it_was_trained_with(tmp_path):
    """The results tables' last column: named for every agent, the search policy's ground
    truth added to its twins, the object encoder's instance ids when its concepts use it."""
    from ecl_agent.checkpoint import save
    from ecl_agent.registry import AGENTS, training_signal
    for name in AGENTS:
        assert training_signal(name) != "unknown", name
    assert "GT semantic maps" in training_signal("ecl-depth-policy")
    assert "depth labels" in training_signal("ecl-depth-policy")
    (tmp_path / "concepts").mkdir()
    save(tmp_path / "concepts" / "concepts.pt",
         {"model": {}, "config": {"descriptor": {"kind": "pooled+encoder"}}})
    assert "object encoder" in training_signal("ecl", tmp_path)
    assert "object encoder" not in training_signal("ecl-geometric", tmp_path)  # none there
