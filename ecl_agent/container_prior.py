"""Where hidden things are kept: which closed receptacle to open when a target is not in
sight.

Objects in a closed fridge, cabinet, drawer or microwave never show up on the map, so
the semantic search prior alone cannot find them. The demonstrations say where such
objects were found: whenever the expert opened a receptacle and then picked something
up from it, that (object class, receptacle class) pair is counted. Counted from the
demonstrations' own action log (``plan.low_actions``: which object was opened, which
was picked up), never from any frame's labels. No training.

:meth:`ContainerPrior.weights` gives each openable receptacle class a probability of
holding a target: the counts, plus a small pseudo-count for every class that accepts
it (the receptacle's static affordances, as in the program templates), so the
executor's last resort is to look inside every closed receptacle it has mapped. The
executor spreads a class's probability over its mapped instances, so the one fridge
comes before the seventh cabinet when both are as likely to hold a pot.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

from ecl_sim.catalog import CATALOG
from ecl_sim.files import write_text_atomic

CONTAINER_FILE = "container_prior.json"
OPENABLE = tuple(c for c, v in CATALOG.items() if v.openable and v.receptacle)
UNSEEN_COUNT = 0.5  # pseudo-count of a receptacle class that accepts the target


def _cls(object_id: str) -> str:
    return object_id.rsplit("_", 1)[0]


def pairs_from_actions(low_actions: list[dict]) -> list[tuple[str, str]]:
    """(picked class, receptacle class) for each pickup that directly follows an open."""
    out, opened = [], None
    for a in low_actions:
        api = a.get("api_action", {})
        name, oid = api.get("action"), api.get("objectId")
        if name == "OpenObject" and oid:
            opened = _cls(oid)
        elif name == "PickupObject" and oid:
            if opened is not None:
                out.append((_cls(oid), opened))
            opened = None
        elif name in ("PutObject", "CloseObject"):
            opened = None
    return out


class ContainerPrior:
    def __init__(self, counts: dict[str, dict[str, int]] | None = None, trajectories: int = 0):
        self.counts = {k: dict(v) for k, v in (counts or {}).items()}
        self.trajectories = int(trajectories)

    @classmethod
    def from_trajectories(cls, traj_datas) -> "ContainerPrior":
        counts: dict[str, Counter] = defaultdict(Counter)
        n = 0
        for traj in traj_datas:
            n += 1
            for obj, recep in pairs_from_actions(traj["plan"]["low_actions"]):
                counts[obj][recep] += 1
        return cls({k: dict(v) for k, v in counts.items()}, n)

    def weights(self, target: str) -> dict[str, float]:
        """How likely ``target`` is in each openable receptacle class it may be kept in
        (summing to 1): the demonstrations' counts, plus a pseudo-count of
        ``UNSEEN_COUNT`` for each class whose affordances accept it; most likely first."""
        seen = self.counts.get(target, {})
        raw = {c: float(seen.get(c, 0)) + (UNSEEN_COUNT if target in CATALOG[c].accepts else 0.0)
               for c in OPENABLE}
        raw = {c: w for c, w in raw.items() if w > 0}
        total = sum(raw.values())
        return {c: raw[c] / total for c in sorted(raw, key=lambda c: -raw[c])}  # stable

    def order(self, target: str) -> list[str]:
        """Openable receptacle classes to look inside for ``target``, most likely first."""
        return list(self.weights(target))

    def save(self, run_dir) -> Path:
        path = Path(run_dir) / CONTAINER_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps({"trajectories": self.trajectories,
                                            "counts": self.counts}, indent=1, sort_keys=True))
        return path

    @classmethod
    def load(cls, run_dir) -> "ContainerPrior":
        path = Path(run_dir) / CONTAINER_FILE
        try:
            data = json.loads(path.read_text())
            counts = {str(k): {str(r): int(n) for r, n in v.items()}
                      for k, v in data["counts"].items()}
            return cls(counts, int(data["trajectories"]))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"{path}: not a container prior ({e})") from None


def container_prior_from_demonstrations(data_root, split: str = "train") -> ContainerPrior:
    from ecl_sim import dataset as ds
    from ecl_sim.torch_dataset import Frames

    frames = Frames(data_root, split, masks=False)
    return ContainerPrior.from_trajectories(
        ds.load_trajectory(d, verify=False) for d in frames.index.dirs)
