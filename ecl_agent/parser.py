"""ECL's instruction parser: goal instruction -> task type + arguments -> subtask program.

The paper's parser (Ding et al. 2022, Sec. 3.1) fine-tunes a pretrained language model
to predict ALFRED's task type and its arguments; a fixed template per type
(:func:`ecl_sim.programs.build_program`) then expands them into the program. Here:

* **Encoder.** The bundled MiniLM (:func:`ecl_agent.language_model.load_encoder`); the
  word embeddings and the lower ``6 - train_layers`` transformer layers stay frozen
  (they keep the pretrained synonyms that unseen words need), the top layers fine-tune.
* **Heads.** One per output: ``task_type`` (7), ``object_target`` / ``parent_target`` /
  ``mrecep_target`` / ``toggle_target`` (catalog classes + null), ``object_sliced`` (2)
  and ``in_domain`` (2; trained against out-of-domain texts, see
  :func:`ecl_agent.parser_data.negative_texts`). Each head pools the token states with
  its own learned attention query (so the parent head can look at the receptacle's
  words and the object head at the object's), then a LayerNorm and a linear layer.
* **Unknown compounds.** A word the training instructions never had that is two words
  they had ("washbasin") is read as those two ("wash basin";
  :mod:`ecl_agent.vocabulary`); the checkpoint keeps the training vocabulary.
* **Unknown nouns (optional, ``neighbours=True``).** A word still unknown, where a noun
  stands, is rewritten to the seen noun phrase the frozen pretrained MiniLM surely places
  nearest ("skillet" -> "pan"; :mod:`ecl_agent.neighbours`). Off by default: measured,
  it changes little (docs/RESULTS.md).
* **Decoding.** The arg-max of every head, if it is a valid task
  (:func:`ecl_sim.tasks.validate_task`); otherwise the most probable valid combination
  of each head's top candidates. ``confidence = p(in_domain) * min over the six task
  heads of p(chosen value)``, so an inconsistent arg-max (movable_recep with a null
  mrecep) lowers it, and text that is not a household goal gets a low one. If no
  candidate combination is valid, the program is empty and confidence 0.

Result of :meth:`ParserModel.parse`::

    {"task_type", "object_target", "parent_target", "mrecep_target", "toggle_target",
     "object_sliced", "program": [subgoal dicts], "program_text": "1. GotoLocation(...)...",
     "confidence": float in [0, 1]}

Training (:func:`train_parser`) is resumable: ``<out_dir>/parser.pt`` (written with
:mod:`ecl_agent.checkpoint` every ``ckpt_every`` steps and at the end) holds the
trainable weights, the optimizer, the step and the config; the batch order and
dropout of step ``s`` depend only on ``(seed, s)``, so a resumed run equals an
uninterrupted one. Augmentation: a ``mask_rate`` share of the word pieces (or, with
``mask_words``, of the whole words) of each batch is replaced by [MASK], so the heads
also learn to read a word's context ("coffee [MASK]"); a ``paraphrase_rate`` share of
the sentences has its class phrases redrawn among their seen synonyms
(:mod:`ecl_agent.paraphrase`).
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ecl_agent import checkpoint
from ecl_agent.families import family_token, parse_family
from ecl_agent.language_model import DEFAULT_MODEL, load_encoder
from ecl_agent.paraphrase import paraphrase
from ecl_agent.parser_data import ARG_FIELDS, check_examples
from ecl_agent.vocabulary import split_compounds, training_vocabulary
from ecl_sim.catalog import CATALOG
from ecl_sim.tasks import TASK_KEYS, TASK_TYPES, TaskError, validate_task

CHECKPOINT_NAME = "parser"
TASK_HEADS: tuple[str, ...] = ("task_type", *ARG_FIELDS, "object_sliced")
HEADS: tuple[str, ...] = (*TASK_HEADS, "in_domain")
MAX_CHARS = 2000          # longer input is cut before tokenizing (the encoder sees 96 tokens)
IGNORE = -100             # target index of heads a (negative) example does not train


@dataclass
class ParserConfig:
    """What a trained parser needs to be rebuilt; saved in ``parser.pt``."""

    model_name: str = DEFAULT_MODEL
    train_layers: int = 2          # top transformer layers fine-tuned (0..6)
    max_length: int = 96           # tokens per instruction (longer ones are truncated)
    dropout: float = 0.1
    task_types: list = field(default_factory=lambda: list(TASK_TYPES))
    classes: list = field(default_factory=lambda: [None, *CATALOG])  # index 0 = null

    def head_sizes(self) -> dict[str, int]:
        n = len(self.classes)
        return {"task_type": len(self.task_types), "object_target": n, "parent_target": n,
                "mrecep_target": n, "toggle_target": n, "object_sliced": 2, "in_domain": 2}


# --------------------------------------------------------------------------------------
# The network
# --------------------------------------------------------------------------------------

class _AttentionHead(nn.Module):
    """Attention pooling with one learned query, then LayerNorm + linear: [B,T,D] -> [B,K]."""

    def __init__(self, width: int, classes: int, dropout: float):
        super().__init__()
        self.query = nn.Parameter(torch.randn(width) * width ** -0.5)
        self.norm = nn.LayerNorm(width)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(width, classes)

    def forward(self, states: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        scores = (states @ self.query) / math.sqrt(states.shape[-1])      # [B, T]
        scores = scores.masked_fill(mask == 0, torch.finfo(scores.dtype).min)
        pooled = (scores.softmax(-1).unsqueeze(-1) * states).sum(1)        # [B, D]
        return self.out(self.drop(self.norm(pooled)))


class ParserNet(nn.Module):
    """Encoder + one attention head per output; ``forward`` gives logits per head."""

    def __init__(self, encoder_model: nn.Module, config: ParserConfig):
        super().__init__()
        self.encoder = encoder_model
        width = int(encoder_model.config.hidden_size)
        self.heads = nn.ModuleDict({name: _AttentionHead(width, k, config.dropout)
                                    for name, k in config.head_sizes().items()})
        self._freeze(config.train_layers)

    def _freeze(self, train_layers: int) -> None:
        layers = self.encoder.encoder.layer
        if not 0 <= train_layers <= len(layers):
            raise ValueError(f"train_layers: expected 0..{len(layers)}, got {train_layers}")
        for p in self.encoder.parameters():
            p.requires_grad_(False)
        for layer in layers[len(layers) - train_layers:]:
            for p in layer.parameters():
                p.requires_grad_(True)

    def forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor) -> dict:
        """Logits ``{head: [B, K_head]}`` for token ids ``[B, T]``."""
        states = self.encoder(input_ids=input_ids,
                              attention_mask=attention_mask).last_hidden_state
        return {name: head(states, attention_mask) for name, head in self.heads.items()}

    def trainable_state(self) -> dict[str, torch.Tensor]:
        """The weights training changes (frozen ones come from the bundled encoder)."""
        names = {n for n, p in self.named_parameters() if p.requires_grad}
        return {k: v for k, v in self.state_dict().items() if k in names}


def build_net(config: ParserConfig, seed: int = 0) -> tuple[ParserNet, object]:
    """(network with freshly initialised heads, tokenizer); deterministic given ``seed``."""
    encoder = load_encoder(config.model_name)
    torch.manual_seed(seed)
    net = ParserNet(encoder.model, config)
    return net, encoder.tokenizer


# --------------------------------------------------------------------------------------
# Targets and loss
# --------------------------------------------------------------------------------------

def encode_targets(tasks: list[dict | None], config: ParserConfig) -> dict[str, torch.Tensor]:
    """Class indices per head, ``[B]`` each; a ``None`` task is an out-of-domain text."""
    cls_index = {c: i for i, c in enumerate(config.classes)}
    type_index = {t: i for i, t in enumerate(config.task_types)}
    out = {h: [] for h in HEADS}
    for task in tasks:
        out["in_domain"].append(int(task is not None))
        if task is None:
            for h in TASK_HEADS:
                out[h].append(IGNORE)
            continue
        out["task_type"].append(type_index[task["task_type"]])
        for f in ARG_FIELDS:
            out[f].append(cls_index[task[f]])
        out["object_sliced"].append(int(task["object_sliced"]))
    return {h: torch.tensor(v, dtype=torch.long) for h, v in out.items()}


def parser_loss(logits: dict, targets: dict) -> torch.Tensor:
    """Sum over heads of the mean cross-entropy (ignored targets excluded)."""
    loss = logits["in_domain"].new_zeros(())
    for h in HEADS:
        if (targets[h] != IGNORE).any():
            loss = loss + nn.functional.cross_entropy(logits[h], targets[h], ignore_index=IGNORE)
    return loss


# --------------------------------------------------------------------------------------
# Decoding
# --------------------------------------------------------------------------------------

def _label(config: ParserConfig, head: str, index: int):
    if head == "task_type":
        return config.task_types[index]
    if head == "object_sliced":
        return bool(index)
    return config.classes[index]


def _valid(task: dict) -> bool:
    try:
        validate_task(task)
    except TaskError:
        return False
    return True


def _candidates(probs: dict[str, np.ndarray], top: int = 3) -> dict[str, list[int]]:
    """Each task head's ``top`` most probable indices (arg heads: plus null, index 0)."""
    out = {}
    for h in TASK_HEADS:
        order = list(np.argsort(-probs[h])[:top])
        if h in ARG_FIELDS and 0 not in order:
            order.append(0)
        out[h] = order
    return out


def decode(probs: dict[str, np.ndarray], config: ParserConfig) -> tuple[dict, float]:
    """(task dict, confidence) from one instruction's per-head probabilities ``{h: [K]}``.

    The arg-max if valid, else the most probable valid combination of the candidates;
    if none is valid, the arg-max task (invalid) and confidence 0.
    """
    def task_of(idx: dict) -> dict:
        return {h: _label(config, h, int(i)) for h, i in idx.items()}

    def confidence(idx: dict) -> float:
        p = min(float(probs[h][i]) for h, i in idx.items())
        return p * float(probs["in_domain"][1])

    best = {h: int(np.argmax(probs[h])) for h in TASK_HEADS}
    if _valid(task_of(best)):
        return task_of(best), confidence(best)
    cands = _candidates(probs)
    logp = {h: np.log(np.maximum(probs[h], 1e-12)) for h in TASK_HEADS}
    combos = sorted(itertools.product(*(cands[h] for h in TASK_HEADS)),
                    key=lambda c: -sum(logp[h][i] for h, i in zip(TASK_HEADS, c)))
    for combo in combos:
        idx = dict(zip(TASK_HEADS, combo))
        if _valid(task_of(idx)):
            return task_of(idx), confidence(idx)
    return task_of(best), 0.0


# --------------------------------------------------------------------------------------
# The trained parser
# --------------------------------------------------------------------------------------

def _check_texts(texts: object) -> list[str]:
    if isinstance(texts, str) or not isinstance(texts, (list, tuple)):
        raise ValueError(f"texts: expected a list of strings, got {type(texts).__name__}")
    for i, t in enumerate(texts):
        if not isinstance(t, str):
            raise ValueError(f"texts[{i}]: expected a string, got {type(t).__name__}")
        if not t.strip():
            raise ValueError(f"texts[{i}]: empty instruction")
    return [t[:MAX_CHARS] for t in texts]


class ParserModel:
    """A trained parser: ``ParserModel.load(run_dir).parse("put a mug in the sink")``."""

    def __init__(self, net: ParserNet, tokenizer, config: ParserConfig,
                 vocabulary: frozenset[str] = frozenset(), neighbours: bool = False):
        self.net = net.eval()
        self.tokenizer = tokenizer
        self.config = config
        self.vocabulary = vocabulary  # training words; empty: compounds are not split
        # Rewrite unknown words to their nearest seen entry (ecl_agent.neighbours).
        self.neighbours = neighbours
        self._seen_words = None

    @classmethod
    def load(cls, run_dir: str | Path, neighbours: bool = False) -> ParserModel:
        """Load ``<run_dir>/parser.pt`` (CheckpointError names the file if unreadable);
        ``neighbours``: the nearest-seen-word fallback for unknown words."""
        path = Path(run_dir) / f"{CHECKPOINT_NAME}.pt"
        payload = checkpoint.load(path)
        config = ParserConfig(**payload["config"]["parser"])
        net, tokenizer = build_net(config)
        missing, unexpected = net.load_state_dict(payload["model"], strict=False)
        lacking = sorted(set(net.trainable_state()) & set(missing))
        if unexpected or lacking:
            raise checkpoint.CheckpointError(path, "weights do not fit the parser network "
                                             f"(unexpected {unexpected[:3]}, missing "
                                             f"{lacking[:3]})")
        if "vocabulary" not in payload:
            warnings.warn(f"{path} holds no training vocabulary (it predates it): unknown "
                          "compound words such as 'washbasin' are not split; retrain with "
                          "`ecl train parser` to get it", stacklevel=2)
        return cls(net, tokenizer, config, frozenset(payload.get("vocabulary", ())),
                   neighbours=neighbours)

    def normalise(self, text: str) -> str:
        """``text`` as the network reads it: unknown compounds split
        (:mod:`ecl_agent.vocabulary`), then, with ``neighbours``, unknown words the
        pretrained encoder places surely near a seen word rewritten to it
        (:func:`ecl_agent.neighbours.rewrite_unknown`)."""
        text = split_compounds(text, self.vocabulary)
        if not self.neighbours or not self.vocabulary:
            return text
        from ecl_agent.neighbours import SeenWords, rewrite_unknown
        if self._seen_words is None:
            self._seen_words = SeenWords(load_encoder(self.config.model_name))
        return rewrite_unknown(text, self.vocabulary, self._seen_words)[0]

    def tokenize(self, texts: list[str]) -> dict:
        return self.tokenizer(list(texts), padding=True, truncation=True,
                              max_length=self.config.max_length, return_tensors="pt")

    @torch.no_grad()
    def probabilities(self, texts: list[str]) -> dict[str, np.ndarray]:
        """Per-head probabilities ``{head: [N, K]}`` (no input checks; see parse_batch)."""
        self.net.eval()
        batch = self.tokenize(texts)
        logits = self.net(batch["input_ids"], batch["attention_mask"])
        return {h: v.softmax(-1).numpy() for h, v in logits.items()}

    def parse(self, text: str, knife: str = "Knife") -> dict:
        """Parse one instruction; ValueError for a non-string or empty one."""
        if not isinstance(text, str):
            raise ValueError(f"text: expected a string, got {type(text).__name__}")
        return self.parse_batch([text], knife=knife)[0]

    def parse_batch(self, texts: list[str], knife: str = "Knife",
                    batch_size: int = 64) -> list[dict]:
        """Parse instructions in length-sorted batches; results in input order.

        ``knife`` is the knife class sliced programs use (the scene's, see
        :func:`ecl_sim.tasks.knife_class`). ValueError names an empty or non-string text.
        """
        texts = [self.normalise(t) for t in _check_texts(texts)]
        order = sorted(range(len(texts)), key=lambda i: len(texts[i]))
        results: list[dict | None] = [None] * len(texts)
        for start in range(0, len(order), batch_size):
            chunk = order[start:start + batch_size]
            probs = self.probabilities([texts[i] for i in chunk])
            for row, i in enumerate(chunk):
                row_probs = {h: p[row] for h, p in probs.items()}
                task, conf = decode(row_probs, self.config)
                results[i] = _result(task, conf, knife,
                                     read_families(texts[i], task, row_probs, self.config))
        return results


def read_families(text: str, task: dict, probs: dict[str, np.ndarray],
                  config: ParserConfig) -> dict[str, list[str]]:
    """``{field: members}`` for each argument the text names only by a word several
    classes share (:func:`ecl_agent.families.parse_family`: "the lamp"), the members
    ordered by the field head's probability (the parser's class first)."""
    out = {}
    index = {c: i for i, c in enumerate(config.classes)}
    for f in ARG_FIELDS:
        members = parse_family(text, task[f]) if task[f] is not None else None
        if members:
            others = sorted((c for c in members if c != task[f]),
                            key=lambda c: -float(probs[f][index[c]]))
            out[f] = [task[f], *others]
    return out


def _result(task: dict, confidence: float, knife: str,
            families: dict[str, list[str]] | None = None) -> dict:
    """The parse: the task's fields, ``families`` (``{field: family token}``), the
    program and its text, ``alternatives`` (``{class in the program: the other members
    of its family, likeliest first}``: what the executor may take where the program's
    class is nowhere to be found) and the confidence."""
    from ecl_sim.programs import build_program, program_to_text
    families = families or {}
    try:
        program = build_program(task, knife=knife)
    except ValueError:
        program, confidence = [], 0.0
    out = {k: task[k] for k in TASK_KEYS}
    out.update(families={f: family_token(tuple(m)) for f, m in families.items()},
               program=program, program_text=program_to_text(program),
               alternatives={m[0]: m[1:] for m in families.values()},
               confidence=round(float(confidence), 6))
    return out


# --------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------

@dataclass
class TrainConfig:
    """Optimisation settings; saved with the checkpoint."""

    steps: int = 450
    batch_size: int = 32
    lr: float = 1e-4               # fine-tuned encoder layers
    head_lr: float = 2e-3          # attention heads
    warmup: float = 0.05           # fraction of steps with linearly rising learning rate
    weight_decay: float = 0.01
    negative_rate: float = 0.1     # share of each batch that is out-of-domain text
    mask_rate: float = 0.15        # share of word pieces replaced by [MASK] (augmentation)
    mask_words: bool = False       # mask whole words (all their pieces) instead of pieces
    paraphrase_rate: float = field(default=0.0, metadata={"help": (
        "share of training sentences whose class phrases are redrawn among their "
        "classes' other seen-split synonyms, per step (augmentation; "
        "ecl_agent.paraphrase)")})
    ckpt_every: int = 250
    seed: int = 0


def _lr_scale(step: int, cfg: TrainConfig) -> float:
    """Linear warm-up then linear decay to zero, as a function of the step only."""
    warm = max(1, int(cfg.warmup * cfg.steps))
    if step < warm:
        return (step + 1) / warm
    return max(0.0, (cfg.steps - step) / max(1, cfg.steps - warm))


def _batch_indices(step: int, n: int, size: int, seed: int) -> np.ndarray:
    """Indices of step ``step``'s batch: epochs are seeded permutations of ``range(n)``."""
    per_epoch = max(1, n // size)
    epoch, k = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, 11, epoch]).permutation(n)
    return perm[k * size:(k + 1) * size]


def _optimizer(net: ParserNet, cfg: TrainConfig) -> torch.optim.Optimizer:
    heads = [p for p in net.heads.parameters()]
    encoder = [p for p in net.encoder.parameters() if p.requires_grad]
    groups = [{"params": heads, "lr": cfg.head_lr, "base_lr": cfg.head_lr}]
    if encoder:
        groups.append({"params": encoder, "lr": cfg.lr, "base_lr": cfg.lr})
    return torch.optim.AdamW(groups, weight_decay=cfg.weight_decay)


def _default_examples(out_dir: Path, progress: bool, conventions: bool) -> list[dict]:
    from ecl_agent.parser_data import DEFAULT_TRAIN_EXAMPLES, TRAIN_CATALOG_SHARE, cached_examples
    return cached_examples(out_dir / "cache", "train", DEFAULT_TRAIN_EXAMPLES,
                           progress=progress, catalog_share=TRAIN_CATALOG_SHARE,
                           conventions=conventions)


def _step_batch(step, examples, negatives, cfg, model_cfg, tokenizer):
    n_neg = round(cfg.batch_size * cfg.negative_rate) if negatives else 0
    pos = _batch_indices(step, len(examples), cfg.batch_size - n_neg, cfg.seed)
    neg = _batch_indices(step, len(negatives), n_neg, cfg.seed + 1) if n_neg else []
    texts = _paraphrased([examples[i]["text"] for i in pos], step, cfg)
    texts += [negatives[i] for i in neg]
    tasks = [examples[i]["task"] for i in pos] + [None] * len(neg)
    batch = tokenizer(texts, padding=True, truncation=True, max_length=model_cfg.max_length,
                      return_tensors="pt")
    if cfg.mask_rate > 0:
        mask = _mask_words if cfg.mask_words else _mask_tokens
        batch["input_ids"] = mask(batch, tokenizer, cfg.mask_rate)
    return batch, encode_targets(tasks, model_cfg)


def _paraphrased(texts: list[str], step: int, cfg: TrainConfig) -> list[str]:
    """Step ``step``'s sentences after paraphrase augmentation
    (:func:`ecl_agent.paraphrase.paraphrase` at ``cfg.paraphrase_rate``), drawn from
    ``(seed, step)`` alone."""
    if cfg.paraphrase_rate <= 0:
        return texts
    rng = np.random.default_rng([cfg.seed, 13, step])
    return [paraphrase(t, rng, cfg.paraphrase_rate) for t in texts]


def _mask_tokens(batch: dict, tokenizer, rate: float) -> torch.Tensor:
    """Input ids with a ``rate`` share of the real word pieces (not [CLS]/[SEP]/padding)
    replaced by [MASK], drawn from torch's generator (seeded per step)."""
    ids = batch["input_ids"].clone()
    special = torch.tensor([[t in tokenizer.all_special_ids for t in row] for row in ids.tolist()])
    drop = (torch.rand(ids.shape) < rate) & ~special & (batch["attention_mask"] == 1)
    ids[drop] = tokenizer.mask_token_id
    return ids


def _mask_words(batch, tokenizer, rate: float) -> torch.Tensor:
    """Input ids with a ``rate`` share of the words replaced by [MASK], every word piece
    of a chosen word ("ref ##ri ##ger ##ated"), so the heads learn to read the context
    of a word they do not know ("coffee [MASK]" is a mug); torch's generator, per step."""
    ids = batch["input_ids"].clone()
    for row in range(ids.shape[0]):
        words = batch.word_ids(row)
        n_words = max((w for w in words if w is not None), default=-1) + 1
        drop = (torch.rand(n_words) < rate).tolist()
        for col, w in enumerate(words):
            if w is not None and drop[w]:
                ids[row, col] = tokenizer.mask_token_id
    return ids


def _save(out_dir: Path, net, opt, step, model_cfg, cfg, extra: dict) -> Path:
    payload = {"model": net.trainable_state(), "optimizer": opt.state_dict(), "step": step,
               "config": {"parser": asdict(model_cfg), "train": asdict(cfg)}, **extra}
    return checkpoint.save(out_dir / f"{CHECKPOINT_NAME}.pt", payload)


def train_parser(out_dir: str | Path, *, examples: list[dict] | None = None, steps: int = 450,
                 seed: int = 0, progress: bool = True, model_name: str = DEFAULT_MODEL,
                 train_layers: int = 2, batch_size: int = 32, ckpt_every: int = 250,
                 negative_rate: float = 0.1, mask_rate: float = 0.15,
                 mask_words: bool = False, paraphrase_rate: float = 0.0,
                 conventions: bool | None = None) -> dict:
    """Fine-tune the parser on ``examples`` (default: 20,000 generated train-split
    instructions, cached in ``<out_dir>/cache``, phrased with the human conventions
    unless ``conventions`` is False; default
    :data:`~ecl_agent.parser_data.TRAIN_CONVENTIONS`) for ``steps`` steps; resumes from
    ``<out_dir>/parser.pt`` if present. Returns a summary dict (steps, resumed_from,
    loss, seconds, examples, path)."""
    from tqdm import tqdm

    from ecl_agent.parser_data import negative_texts
    out_dir = Path(out_dir)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps: expected a positive integer, got {steps!r}")
    if not 0.0 <= paraphrase_rate <= 1.0:
        raise ValueError(f"paraphrase_rate: expected a share in [0, 1], got {paraphrase_rate!r}")
    from ecl_agent.parser_data import TRAIN_CONVENTIONS
    conventions = TRAIN_CONVENTIONS if conventions is None else bool(conventions)
    examples = check_examples(examples if examples is not None
                              else _default_examples(out_dir, progress, conventions))
    cfg = TrainConfig(steps=steps, batch_size=batch_size, ckpt_every=ckpt_every,
                      negative_rate=negative_rate, mask_rate=mask_rate,
                      mask_words=mask_words, paraphrase_rate=paraphrase_rate, seed=seed)
    model_cfg = ParserConfig(model_name=model_name, train_layers=train_layers)
    negatives = negative_texts(examples, max(64, len(examples) // 10), seed) \
        if negative_rate > 0 else []
    net, tokenizer = build_net(model_cfg, seed)
    opt = _optimizer(net, cfg)
    start = _resume(out_dir, net, opt, model_cfg)
    extra = {"examples": len(examples),
             "vocabulary": sorted(training_vocabulary(e["text"] for e in examples))}
    t0, losses = time.time(), []
    bar = tqdm(total=steps, initial=min(start, steps), desc="train parser", unit="step",
               disable=not progress)
    net.train()
    for step in range(start, steps):
        torch.manual_seed(seed * 1_000_003 + step)
        batch, targets = _step_batch(step, examples, negatives, cfg, model_cfg, tokenizer)
        for g in opt.param_groups:
            g["lr"] = g["base_lr"] * _lr_scale(step, cfg)
        loss = parser_loss(net(batch["input_ids"], batch["attention_mask"]), targets)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        bar.update(1)
        bar.set_postfix(loss=f"{np.mean(losses[-50:]):.3f}")
        if (step + 1) % cfg.ckpt_every == 0 and step + 1 < steps:
            _save(out_dir, net, opt, step + 1, model_cfg, cfg, extra)
    bar.close()
    if start < steps:
        _save(out_dir, net, opt, steps, model_cfg, cfg, extra)
    seconds = time.time() - t0
    return {"path": str(out_dir / f"{CHECKPOINT_NAME}.pt"), "steps": steps,
            "resumed_from": start, "examples": len(examples), "negatives": len(negatives),
            "loss": float(np.mean(losses[-50:])) if losses else None,
            "seconds": round(seconds, 1),
            "seconds_per_step": round(seconds / max(1, steps - start), 4)}


def _resume(out_dir: Path, net: ParserNet, opt, model_cfg: ParserConfig) -> int:
    """Load ``parser.pt`` into ``net``/``opt`` if present; the step to continue from."""
    payload = checkpoint.latest(out_dir, CHECKPOINT_NAME)
    if payload is None:
        return 0
    saved = payload["config"]["parser"]
    if saved != asdict(model_cfg):
        diff = sorted(k for k in saved if saved[k] != asdict(model_cfg).get(k))
        raise ValueError(f"{out_dir / (CHECKPOINT_NAME + '.pt')}: was trained with other "
                         f"parser settings ({', '.join(diff)}); use another out_dir")
    net.load_state_dict(payload["model"], strict=False)
    opt.load_state_dict(payload["optimizer"])
    return int(payload["step"])
