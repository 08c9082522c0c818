"""``VideoConfig``: the video baseline's architecture, data and training settings, one
place for each default (``ecl train video``'s flags are built from these fields)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields


def _field(default, help: str, **metadata):
    return field(default=default, metadata={"help": help, **metadata})


@dataclass(frozen=True)
class VideoConfig:
    """Every setting of the video QA model and of its training."""

    image_size: int = _field(32, "frames are resized to this side, pixels (the CNN input)")
    frames: int = _field(16, "frames per exploration, evenly spaced (the model's clip)")
    widths: tuple = _field((16, 32, 64, 128), "CNN channels of the four stride-2 stages")
    hidden: int = _field(256, "width of the fused video + question features")
    dropout: float = _field(0.2, "dropout before the heads")
    scenes: int = _field(120, "train scenes used (the split's first N)")
    variants: int = _field(2, "phrasings of each training question")
    steps: int = _field(1200, "optimisation steps")
    batch: int = _field(16, "questions per step")
    lr: float = _field(1e-3, "AdamW peak learning rate (warm-up, then cosine)")
    weight_decay: float = _field(0.01, "AdamW weight decay")
    checkpoint_every: int = _field(250, "steps between checkpoints")
    seed: int = _field(0, "random seed (initialisation, batches)")

    def __post_init__(self):
        for name in ("image_size", "frames", "hidden", "scenes", "variants", "steps", "batch",
                     "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"video config: {name} must be >= 1, got "
                                 f"{getattr(self, name)!r}")
        if len(self.widths) != 4 or any(int(w) < 4 for w in self.widths):
            raise ValueError(f"video config: widths must be four channel counts >= 4, got "
                             f"{self.widths!r}")
        if self.image_size % 16:
            raise ValueError(f"video config: image_size must be a multiple of 16, got "
                             f"{self.image_size}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"video config: dropout must be in [0, 1), got {self.dropout!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(d["widths"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "VideoConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"video config: unknown fields {unknown}")
        d = dict(d)
        if "widths" in d:
            d["widths"] = tuple(int(w) for w in d["widths"])
        return cls(**d)

    def changes(self, other: "VideoConfig", ignore=("steps", "checkpoint_every")) -> list[str]:
        """``"name old -> new"`` for each field (outside ``ignore``) where ``other``
        differs."""
        return [f"{f.name} {getattr(self, f.name)!r} -> {getattr(other, f.name)!r}"
                for f in fields(self) if f.name not in ignore
                and getattr(self, f.name) != getattr(other, f.name)]
