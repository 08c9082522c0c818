"""The agents the benchmark can evaluate, by name, built from a models directory.

A models directory holds one sub-directory per trained module, as ``ecl train all``
writes it: ``parser/``, ``depth/`` (self-supervised), ``depth_supervised/``,
``proposals/``, ``concepts/`` and ``prior/`` (the semantic search prior and the
container prior).
"""

from __future__ import annotations

from pathlib import Path

AGENTS: tuple[str, ...] = ("ecl", "ecl-depth", "ecl-oracle", "expert", "noop", "random")
NO_MODELS: tuple[str, ...] = ("expert", "noop", "random")  # agents that load nothing
DEPTH_DIR = {"ecl": "depth", "ecl-depth": "depth_supervised"}


def _need(models: Path, sub: str) -> Path:
    path = Path(models) / sub
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: missing; train it with `ecl train {sub.split('_')[0]}"
                                f" --out {path}` or `ecl train all --out {models}`")
    return path


def load_prior(models: Path):
    from ecl_agent.search_prior import PRIOR_FILE, SearchPrior
    path = Path(models) / "prior"
    return SearchPrior.load(path) if (path / PRIOR_FILE).exists() else None


def load_containers(models: Path):
    """The container prior in ``models/prior``, or None (then only the receptacles'
    affordances order the search)."""
    from ecl_agent.container_prior import CONTAINER_FILE, ContainerPrior
    path = Path(models) / "prior"
    return ContainerPrior.load(path) if (path / CONTAINER_FILE).exists() else None


def load_perception(name: str, models: Path):
    """The perception of agent ``name``: learned modules, or the oracle's ground truth."""
    from ecl_agent.perception import LearnedPerception, OraclePerception
    if name == "ecl-oracle":
        return OraclePerception()
    from ecl_agent.concepts import ConceptModel
    from ecl_agent.depth import DepthModel
    from ecl_agent.proposals import ProposalModel
    return LearnedPerception(DepthModel.load(_need(models, DEPTH_DIR[name])),
                             ProposalModel.load(_need(models, "proposals")),
                             ConceptModel.load(_need(models, "concepts")))


def require_models(name: str, models: str | Path | None) -> None:
    """Raise, naming the missing directory, unless ``models`` holds what agent ``name``
    loads (checked without loading anything, so a sweep fails before it starts)."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; expected one of {', '.join(AGENTS)}")
    if name in NO_MODELS:
        return
    if models is None:
        raise ValueError(f"agent {name!r} needs --models DIR (trained modules)")
    _need(Path(models), "parser")
    if name != "ecl-oracle":
        for sub in (DEPTH_DIR[name], "proposals", "concepts"):
            _need(Path(models), sub)


def model_dirs(name: str, models: str | Path | None) -> dict[str, Path]:
    """The model directories agent ``name`` loads, by module (for its provenance)."""
    require_models(name, models)
    if name in NO_MODELS:
        return {}
    subs = ["parser"] + ([] if name == "ecl-oracle" else [DEPTH_DIR[name], "proposals",
                                                         "concepts"])
    if (Path(models) / "prior").is_dir():
        subs.append("prior")
    return {sub: Path(models) / sub for sub in subs}


def make_agent(name: str, models: str | Path | None = None, fusion: str = "bayes"):
    """A fresh agent ``name`` (one of :data:`AGENTS`)."""
    require_models(name, models)
    if name == "expert":
        from ecl_sim.expert_agent import ExpertAgent
        return ExpertAgent()
    if name in ("noop", "random"):
        from ecl_sim.floor_agents import NoopAgent, RandomAgent
        return NoopAgent() if name == "noop" else RandomAgent()
    from ecl_agent.agent import ECLAgent
    from ecl_agent.parser import ParserModel
    models = Path(models)
    parser = ParserModel.load(_need(models, "parser"))
    access = "oracle" if name == "ecl-oracle" else "sensors"
    perception = load_perception(name, models)
    return ECLAgent(parser, perception, access=access,
                    prior=load_prior(models), fusion=fusion, name=name,
                    containers=load_containers(models), floor_ratio=floor_ratio(perception))


def floor_ratio(perception) -> float:
    """The map's obstacle-rule ratio for the sigma ``perception`` feeds it: lower for a
    depth's scale-disagreement sigma (:data:`ecl_agent.semantic_map.SCALES_FLOOR_RATIO`)."""
    from ecl_agent.semantic_map import SCALES_FLOOR_RATIO, MapConfig
    depth = getattr(perception, "depth_model", None)
    return SCALES_FLOOR_RATIO if getattr(depth, "sigma", None) == "scales" \
        else MapConfig.floor_ratio
