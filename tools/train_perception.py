"""CLI glue for training the perception models (``ecl train proposals|concepts``).

Every training flag is a field of the module's config dataclass
(:class:`~ecl_agent.proposals.ProposalConfig`, :class:`~ecl_agent.concept_recipe_paper.
PaperConfig`, :class:`~ecl_agent.concept_recipe_propagated.PropagatedConfig`), its
default stated there once::

    ecl train proposals --data D --out M/proposals
    ecl train concepts --data D --proposals-dir M/proposals --out M/concepts_paper
    # the shipped recipe: interaction-mask anchors propagated along instance ids,
    # self-training; with the object encoder and metric cues, as `ecl train all` runs it
    ecl train concepts --recipe propagated --data D --proposals-dir M/proposals \\
        --encoder-dir M/encoder --depth-dir M/depth --out M/concepts
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ecl_agent.concept_recipe_paper import PaperConfig
from ecl_agent.concept_recipe_propagated import PropagatedConfig
from ecl_agent.configs import help_of
from ecl_agent.proposals import ProposalConfig
from tools.config_flags import add_config_flags, config_of, flag, given

RECIPES = {"paper": PaperConfig, "propagated": PropagatedConfig}


def _add_run_arguments(p: argparse.ArgumentParser, checkpoint: str) -> None:
    p.add_argument("--data", required=True, help="dataset root (holds the train split)")
    p.add_argument("--out", required=True, help=f"run directory ({checkpoint}; resumes)")


def add_proposals_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    _add_run_arguments(p, "proposals.pt")
    add_config_flags(p, ProposalConfig)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def run_proposals(args) -> dict:
    import torch
    from ecl_agent.proposals import train_proposals
    torch.set_num_threads(1)
    return train_proposals(args.data, args.out, config_of(ProposalConfig, args),
                           progress=not args.no_progress)


def recipe_fields() -> dict[str, list[str]]:
    """Each concept setting -> the recipes that have it (in RECIPES order)."""
    out: dict[str, list[str]] = {}
    for recipe, cls in RECIPES.items():
        for f in dataclasses.fields(cls):
            out.setdefault(f.name, []).append(recipe)
    return out


def _add_recipe_flags(p: argparse.ArgumentParser) -> None:
    """One flag per field of either recipe's config; defaults None, so each recipe's own
    default applies (both listed in the help)."""
    shared = p.add_argument_group("settings (fields of PaperConfig / PropagatedConfig)")
    for name, recipes in recipe_fields().items():
        helps = {r: help_of(RECIPES[r], name) for r in recipes}
        text = next(iter(helps.values())) if len(set(helps.values())) == 1 else \
            "; ".join(f"{r}: {h}" for r, h in helps.items())
        defaults = ", ".join(f"{r}: {getattr(RECIPES[r](), name)}" for r in recipes)
        shared.add_argument(flag(name), type=type(getattr(RECIPES[recipes[0]](), name)),
                            default=None, help=f"{text} (default {defaults})")


def add_concepts_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    _add_run_arguments(p, "concepts.pt")
    p.add_argument("--proposals-dir", required=True, help="trained proposal run directory")
    p.add_argument("--recipe", choices=sorted(RECIPES), default="paper",
                   help="paper: frame-level Hungarian matching of program words on the "
                        "network's proposals; propagated: interaction-mask anchors carried "
                        "along the instance id through the demonstration, cross-entropy, "
                        "self-training (default paper)")
    p.add_argument("--depth-dir", default=None,
                   help="propagated recipe: trained depth run; features carry metric cues "
                        "(size, height) from its predicted depth; the agent must then use "
                        "that depth too")
    p.add_argument("--encoder-dir", default=None,
                   help="trained object encoder run: its embedding joins the proposal features "
                        "(the agent then loads MODELS/encoder too)")
    _add_recipe_flags(p)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def recipe_config(args):
    """The config of ``args.recipe`` with the flags given; a flag of the other recipe
    only is refused by name."""
    cls = RECIPES[args.recipe]
    own = {f.name for f in dataclasses.fields(cls)}
    foreign = sorted(set(given_all(args)) - own)
    if foreign:
        raise SystemExit(f"{', '.join(flag(n) for n in foreign)}: not a setting of the "
                         f"{args.recipe} recipe")
    return config_of(cls, args)


def given_all(args) -> dict:
    return {k: v for cls in RECIPES.values() for k, v in given(cls, args).items()}


def run_concepts(args) -> dict:
    import torch
    torch.set_num_threads(args.threads or 1)
    config = recipe_config(args)
    progress = not args.no_progress
    if args.recipe == "propagated":
        from ecl_agent.concept_recipe_propagated import train_propagated
        return train_propagated(args.data, args.out, config, proposals_dir=args.proposals_dir,
                                encoder_dir=args.encoder_dir, depth_dir=args.depth_dir,
                                progress=progress)
    if args.depth_dir:
        raise SystemExit("--depth-dir (metric cues) needs --recipe propagated")
    from ecl_agent.concept_recipe_paper import train_concepts
    return train_concepts(args.data, args.out, config, proposals_dir=args.proposals_dir,
                          encoder_dir=args.encoder_dir, progress=progress)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.train_perception",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="model", required=True)
    add_proposals_arguments(sub.add_parser("proposals", help="class-agnostic proposals"))
    add_concepts_arguments(sub.add_parser("concepts", help="the concept learner"))
    args = parser.parse_args(argv)
    summary = run_proposals(args) if args.model == "proposals" else run_concepts(args)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
