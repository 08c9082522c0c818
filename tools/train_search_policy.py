"""``ecl train search-policy``: the learned semantic search policy, trained on the train
scenes' ground-truth semantic maps (privileged supervision, as FILM's policy). Every
flag but ``--out``, ``--threads`` and ``--no-progress`` is a field of
:class:`ecl_agent.search_policy.SearchPolicyConfig`, with its default stated there once.

    ecl train search-policy --out runs/models/search_policy [--steps 3000]
"""

from __future__ import annotations

from ecl_agent.search_policy import SearchPolicyConfig
from tools.config_flags import add_config_flags, config_of


def add_arguments(p) -> None:
    p.add_argument("--out", required=True,
                   help="run directory, MODELS/search_policy (search_policy.pt; resumes)")
    add_config_flags(p, SearchPolicyConfig)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args) -> dict:
    import torch
    from ecl_agent.search_policy_train import train_search_policy
    torch.set_num_threads(max(1, args.threads))
    return train_search_policy(args.out, config_of(SearchPolicyConfig, args),
                               progress=not args.no_progress)
