"""``BCConfig``: the behaviour-cloning baseline's architecture and training settings, one
place for each default (``ecl train bc``'s flags are built from these fields)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

ARCHS: tuple[str, ...] = ("et", "seq2seq")


def _field(default, help: str, **metadata):
    return field(default=default, metadata={"help": help, **metadata})


@dataclass(frozen=True)
class BCConfig:
    """Every setting of the policies (E.T.-style ``et``, ALFRED's ``seq2seq``) and of their
    training; ``heads``, ``layers`` and ``ff_dim`` are the transformer's (``et`` only),
    ``progress_weight`` the progress monitor's (``seq2seq`` only)."""

    arch: str = _field("et", f"architecture, one of {', '.join(ARCHS)}", choices=ARCHS)
    image_size: int = _field(64, "frames are resized to this side, pixels (the CNN input)")
    widths: tuple = _field((16, 32, 64, 128), "CNN channels of the four stride-2 stages")
    d_model: int = _field(128, "width of the policy (transformer, or LSTM state)")
    heads: int = _field(4, "attention heads")
    layers: int = _field(2, "transformer layers")
    ff_dim: int = _field(256, "transformer feed-forward width")
    dropout: float = _field(0.1, "dropout in the transformer")
    pointer_dim: int = _field(32, "channels of the pointer's spatial features")
    max_frames: int = _field(256, "history window, frames (older frames are dropped)")
    max_tokens: int = _field(160, "instruction tokens kept (goal, then the steps)")
    steps: int = _field(3000, "optimisation steps")
    batch: int = _field(8, "demonstrations per step")
    lr: float = _field(1e-3, "AdamW peak learning rate (warm-up, then cosine)")
    weight_decay: float = _field(0.01, "AdamW weight decay")
    mask_weight: float = _field(1.0, "weight of the pointer loss beside the action loss")
    progress_weight: float = _field(0.2, "weight of the progress monitor's MSE (seq2seq)")
    jitter: float = _field(0.1, "colour jitter of training frames (0: none)")
    checkpoint_every: int = _field(250, "steps between checkpoints")
    seed: int = _field(0, "random seed (initialisation, batches, augmentation)")

    def __post_init__(self):
        if self.arch not in ARCHS:
            raise ValueError(f"bc config: unknown arch {self.arch!r}; expected one of "
                             f"{', '.join(ARCHS)}")
        for name in ("image_size", "d_model", "heads", "layers", "ff_dim", "pointer_dim",
                     "max_frames", "max_tokens", "steps", "batch", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"bc config: {name} must be >= 1, got {getattr(self, name)}")
        if len(self.widths) != 4 or any(int(w) < 8 or int(w) % 8 for w in self.widths):
            raise ValueError(f"bc config: widths must be four multiples of 8, got {self.widths}")
        if self.image_size % 16:
            raise ValueError(f"bc config: image_size must be a multiple of 16, "
                             f"got {self.image_size}")
        if self.arch == "seq2seq" and self.d_model % 2:
            raise ValueError(f"bc config: seq2seq needs an even d_model (two LSTM "
                             f"directions), got {self.d_model}")
        if self.d_model % self.heads:
            raise ValueError(f"bc config: d_model {self.d_model} is not divisible by "
                             f"heads {self.heads}")

    @property
    def grid(self) -> int:
        """Side of the pointer's grid of cells (one cell per input pixel)."""
        return self.image_size

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(d["widths"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "BCConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"bc config: unknown fields {unknown}")
        d = dict(d)
        if "widths" in d:
            d["widths"] = tuple(int(w) for w in d["widths"])
        return cls(**d)
