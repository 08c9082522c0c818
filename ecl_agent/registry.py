"""The agents the benchmark can evaluate, by name, built from a models directory.

A models directory holds one sub-directory per trained module, as ``ecl train all``
writes it: ``parser/``, ``depth/`` (self-supervised), ``depth_supervised/``,
``proposals/``, ``encoder/`` (the object encoder, when the concepts were trained on its
features), ``concepts/`` (the propagated recipe), ``concepts_paper/`` (the paper's
recipe, for ``ecl-paper-recipe``), ``concepts_geometric/`` (the propagated recipe with
the geometric tracker, for ``ecl-geometric``) and ``prior/`` (the semantic search prior and the
container prior).
"""

from __future__ import annotations

from pathlib import Path

AGENTS: tuple[str, ...] = ("ecl", "ecl-depth", "ecl-paper-recipe", "ecl-geometric",
                           "ecl-oracle", "expert",
                           "noop", "random", "bc-et", "bc-seq2seq", "ecl-depth-policy",
                           "ecl-oracle-policy")
NO_MODELS: tuple[str, ...] = ("expert", "noop", "random")  # agents that load nothing
DEPTH_DIR = {"ecl": "depth", "ecl-depth": "depth_supervised", "ecl-paper-recipe": "depth",
             "ecl-geometric": "depth"}
# ecl and ecl-depth: the propagated recipe (instance-id tracking, instance-mask
# features); ecl-paper-recipe: the paper's frame-level matching on predicted proposals;
# ecl-geometric: the propagated recipe on predicted proposals tracked by 3-D point
CONCEPTS_DIR = {"ecl": "concepts", "ecl-depth": "concepts", "ecl-paper-recipe": "concepts_paper",
                "ecl-geometric": "concepts_geometric"}
ENCODER_DIR = "encoder"  # the object encoder, when the concepts were trained on its features
# the end-to-end baselines (ecl_baselines.bc, `ecl train bc --out MODELS`): one directory each
BC_DIRS = {"bc-et": "bc_et", "bc-seq2seq": "bc_seq2seq"}
# twins that search with the learned policy (MODELS/search_policy, `ecl train search-policy`)
# instead of the averaged-map prior; everything else is their base agent's
POLICY_TWINS = {"ecl-depth-policy": "ecl-depth", "ecl-oracle-policy": "ecl-oracle"}
POLICY_DIR = "search_policy"


# what each agent's training (or inference, for the oracle) used beyond the
# demonstrations' frames, actions and program words: the results tables' last column.
# Every learned ECL agent's proposal network is trained on class-agnostic instance masks,
# as the paper's Mask R-CNN was; the object encoder (when the models have one) contrasts
# views along instance ids.
TRAINING = {
    "ecl": "propagated recipe: instance-id tracker, GT instance masks; self-supervised depth",
    "ecl-depth": "propagated recipe: instance-id tracker, GT instance masks; depth labels",
    "ecl-paper-recipe": "paper's recipe: matching on predicted proposals; self-supervised depth",
    "ecl-geometric": "propagated recipe: geometric tracker on predicted proposals (predicted "
                     "depth, odometry); self-supervised depth",
    "ecl-oracle": "GT depth and segmentation at inference",
    "bc-et": "behaviour cloning: expert actions and interaction masks",
    "bc-seq2seq": "behaviour cloning: expert actions and interaction masks",
    "expert": "privileged planner", "noop": "none", "random": "none",
}
POLICY_TRAINING = "; search policy: GT semantic maps of train scenes"
ENCODER_TRAINING = "; object encoder: views contrasted along instance ids"


def training_signal(name: str, models: str | Path | None = None) -> str:
    """What agent ``name`` was trained with beyond the demonstrations (privileged signals
    named); with ``models``, whether its concepts read the object encoder's features."""
    base = POLICY_TWINS.get(name, name)
    text = TRAINING.get(base, "unknown")
    if base in CONCEPTS_DIR and models is not None and _uses_encoder(Path(models), base):
        text += ENCODER_TRAINING
    return text + (POLICY_TRAINING if name in POLICY_TWINS else "")


def _uses_encoder(models: Path, name: str) -> bool:
    """Whether the concepts of agent ``name`` in ``models`` were trained on the object
    encoder's features (read from the checkpoint's descriptor; False when absent)."""
    from ecl_agent.concept_model import CHECKPOINT
    from ecl_agent.checkpoint import load
    path = models / CONCEPTS_DIR[name] / f"{CHECKPOINT}.pt"
    if not path.exists():
        return False
    descriptor = load(path).get("config", {}).get("descriptor") or {}
    return "encoder" in str(descriptor.get("kind", ""))


def _need(models: Path, sub: str) -> Path:
    path = Path(models) / sub
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: missing; train it with `ecl train {sub.split('_')[0]}"
                                f" --out {path}` or `ecl train all --out {models}`")
    return path


def _need_bc(models: Path, name: str) -> Path:
    path = models / BC_DIRS[name]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: missing; train it with `ecl train bc --data DATA "
                                f"--out {models} --arch {name.split('-', 1)[1]}`")
    return path


def load_prior(models: Path):
    from ecl_agent.search_prior import PRIOR_FILE, SearchPrior
    path = Path(models) / "prior"
    return SearchPrior.load(path) if (path / PRIOR_FILE).exists() else None


def load_search_policy(models: Path):
    from ecl_agent.search_policy import SearchPolicy
    return SearchPolicy.load(Path(models) / POLICY_DIR)


def _need_policy(models: Path) -> Path:
    path = Path(models) / POLICY_DIR
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: missing; train it with `ecl train search-policy "
                                f"--out {path}`")
    return path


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
    from ecl_agent.concept_model import ConceptModel
    from ecl_agent.depth import DepthModel
    concepts = ConceptModel.load(_need(models, CONCEPTS_DIR[name]))
    return LearnedPerception(DepthModel.load(_need(models, DEPTH_DIR[name])),
                             load_proposals(models, concepts), concepts)


def load_proposals(models: Path, concepts):
    """The proposal model of ``models`` describing proposals as ``concepts`` was trained
    on: with ``models/encoder`` when its features came from the object encoder."""
    from ecl_agent.proposals import load_for
    return load_for(concepts.descriptor, _need(Path(models), "proposals"),
                    Path(models) / ENCODER_DIR)


def require_models(name: str, models: str | Path | None) -> None:
    """Raise, naming the missing directory, unless ``models`` holds what agent ``name``
    loads (checked without loading anything, so a sweep fails before it starts)."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; expected one of {', '.join(AGENTS)}")
    if name in NO_MODELS:
        return
    if models is None:
        raise ValueError(f"agent {name!r} needs --models DIR (trained modules)")
    if name in BC_DIRS:
        _need_bc(Path(models), name)
        return
    if name in POLICY_TWINS:
        _need_policy(Path(models))
        name = POLICY_TWINS[name]
    _need(Path(models), "parser")
    if name != "ecl-oracle":
        for sub in (DEPTH_DIR[name], "proposals", CONCEPTS_DIR[name]):
            _need(Path(models), sub)


def model_dirs(name: str, models: str | Path | None) -> dict[str, Path]:
    """The model directories agent ``name`` loads, by module (for its provenance)."""
    require_models(name, models)
    if name in NO_MODELS:
        return {}
    if name in BC_DIRS:
        return {BC_DIRS[name]: Path(models) / BC_DIRS[name]}
    if name in POLICY_TWINS:
        return {**model_dirs(POLICY_TWINS[name], models), POLICY_DIR: Path(models) / POLICY_DIR}
    subs = ["parser"] + ([] if name == "ecl-oracle" else [DEPTH_DIR[name], "proposals",
                                                         CONCEPTS_DIR[name]])
    optional = ["prior"] if name == "ecl-oracle" else [ENCODER_DIR, "prior"]
    subs += [sub for sub in optional if (Path(models) / sub).is_dir()]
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
    if name in BC_DIRS:
        from ecl_baselines.bc.agent import load_agent
        return load_agent(Path(models) / BC_DIRS[name], name=name)
    from ecl_agent.agent import ECLAgent
    from ecl_agent.parser import ParserModel
    models = Path(models)
    parser = ParserModel.load(_need(models, "parser"))
    base = POLICY_TWINS.get(name, name)
    access = "oracle" if base == "ecl-oracle" else "sensors"
    perception = load_perception(base, models)
    prior = load_search_policy(models) if name in POLICY_TWINS else load_prior(models)
    return ECLAgent(parser, perception, access=access,
                    prior=prior, fusion=fusion, name=name,
                    containers=load_containers(models), floor_ratio=floor_ratio(perception))


def floor_ratio(perception) -> float:
    """The map's obstacle-rule ratio for the sigma ``perception`` feeds it: lower for a
    depth's scale-disagreement sigma (:data:`ecl_agent.semantic_map.SCALES_FLOOR_RATIO`)."""
    from ecl_agent.semantic_map import SCALES_FLOOR_RATIO, MapConfig
    depth = getattr(perception, "depth_model", None)
    return SCALES_FLOOR_RATIO if getattr(depth, "sigma", None) == "scales" \
        else MapConfig.floor_ratio
