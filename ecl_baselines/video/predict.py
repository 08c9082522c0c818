"""``VideoAnswerer``: a trained video model answering questions about an exploration."""

from __future__ import annotations

from pathlib import Path

import torch

from ecl_baselines.video import checkpoint
from ecl_baselines.video.data import KIND_INDEX, QuestionEmbedder, clip, decode
from ecl_baselines.video.model import VideoQA


class VideoAnswerer:
    def __init__(self, model: VideoQA, embedder: QuestionEmbedder):
        self.model = model.eval()
        self.embedder = embedder
        self.config = model.config

    @classmethod
    def load(cls, model_dir: str | Path, embedder: QuestionEmbedder | None = None):
        """The model in ``model_dir`` (:class:`checkpoint.CheckpointError` naming the
        file when it cannot be loaded)."""
        payload, cfg = checkpoint.load(model_dir)
        model = VideoQA(cfg, question_dim=int(payload["question_dim"]))
        try:
            model.load_state_dict(payload["model"])
        except RuntimeError as e:
            raise checkpoint.CheckpointError(checkpoint.checkpoint_path(model_dir),
                                             f"weights do not fit the model "
                                             f"({str(e).splitlines()[0][:200]})") from None
        return cls(model, embedder or QuestionEmbedder())

    @torch.no_grad()
    def answer(self, exploration, questions) -> list[str]:
        """The answer to each question (objects with ``kind`` and ``text``) about one
        exploration (:class:`ecl_sim.exploration.Exploration`)."""
        if not questions:
            return []
        c = clip(exploration.rgb, self.config.frames, self.config.image_size)
        frames = c.unsqueeze(0).expand(len(questions), *c.shape)
        e, n = self.model(frames, self.embedder([q.text for q in questions]))
        out = []
        for k, q in enumerate(questions):
            if q.kind not in KIND_INDEX:
                raise ValueError(f"question kind {q.kind!r}: expected exist or count")
            logits = e[k] if q.kind == "exist" else n[k]
            out.append(decode(q.kind, int(logits.argmax())))
        return out
