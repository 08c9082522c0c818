"""The Seq2Seq policy on its own: the step at ``t`` reads nothing after ``t``, padding
(of the instruction or of a shorter episode in the batch) changes no real step, stepping
the decoder one frame at a time (as the agent does) gives the whole sequence's output, and
training adds the progress monitor's loss towards ``(t + 1) / T`` (E.T. has none)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ecl_baselines.bc.demos import load_demos
from ecl_baselines.bc.model import START, build_policy
from ecl_baselines.bc.train import batch_losses, make_batch

from .conftest import tiny_config


def _inputs(b: int, n_lang: int, n_time: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    lang = torch.randn(b, n_lang, 384, generator=g)
    vecs = torch.randn(b, n_time, 64, generator=g)
    prev = torch.randint(0, START, (b, n_time), generator=g)
    prev[:, 0] = START
    return lang, vecs, prev


def _run(model, lang, vecs, prev, lang_pad=None, time_pad=None):
    b, n_lang, n_time = lang.shape[0], lang.shape[1], vecs.shape[1]
    lang_pad = torch.zeros(b, n_lang, dtype=torch.bool) if lang_pad is None else lang_pad
    time_pad = torch.zeros(b, n_time, dtype=torch.bool) if time_pad is None else time_pad
    with torch.no_grad():
        return model(lang, lang_pad, vecs, prev, time_pad)


def test_a_step_reads_nothing_after_it():
    torch.manual_seed(0)
    model = build_policy(tiny_config(arch="seq2seq")).eval()
    lang, vecs, prev = _inputs(1, 7, 9)
    full = _run(model, lang, vecs, prev)
    vecs2, prev2 = vecs.clone(), prev.clone()
    vecs2[:, 5:] += 3.0
    prev2[:, 5:] = (prev2[:, 5:] + 1) % START
    changed = _run(model, lang, vecs2, prev2)
    assert torch.allclose(full[:, :5], changed[:, :5], atol=1e-6)
    assert not torch.allclose(full[:, 5:], changed[:, 5:], atol=1e-3)


def test_padding_changes_no_real_step():
    torch.manual_seed(0)
    model = build_policy(tiny_config(arch="seq2seq")).eval()
    lang, vecs, prev = _inputs(2, 8, 10)
    lang_pad = torch.zeros(2, 8, dtype=torch.bool)
    lang_pad[1, 5:] = True
    time_pad = torch.zeros(2, 10, dtype=torch.bool)
    time_pad[1, 6:] = True
    lang[1, 5:] = 9.0  # whatever sits in the padding
    batched = _run(model, lang, vecs, prev, lang_pad, time_pad)
    alone = _run(model, lang[1:, :5], vecs[1:, :6], prev[1:, :6])
    assert torch.allclose(batched[1, :6], alone[0], atol=1e-5)
    assert torch.allclose(batched[0], _run(model, lang[:1], vecs[:1], prev[:1])[0], atol=1e-5)


def test_stepping_the_decoder_equals_the_whole_sequence():
    torch.manual_seed(0)
    model = build_policy(tiny_config(arch="seq2seq")).eval()
    lang, vecs, prev = _inputs(1, 6, 8)
    full = _run(model, lang, vecs, prev)
    with torch.no_grad():
        state = model.start(lang, torch.zeros(1, 6, dtype=torch.bool))
        for t in range(8):
            out, state = model.step(state, vecs[:, t], prev[:, t])
            assert torch.allclose(out, full[:, t], atol=1e-5), t


def test_too_long_a_sequence_is_refused():
    model = build_policy(tiny_config(arch="seq2seq", max_frames=4))
    lang, vecs, prev = _inputs(1, 3, 5)
    with pytest.raises(ValueError, match="5 frames exceeds max_tokens 160 / max_frames 4"):
        _run(model, lang, vecs, prev)


@pytest.mark.parametrize("arch", ["et", "seq2seq"])
def test_training_adds_the_progress_monitor_for_seq2seq_only(one_demo, arch):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = tiny_config(arch=arch)
    demos = load_demos(one_demo, cfg.image_size, cfg.grid)
    n = len(demos[0].actions)
    tokens = [np.zeros((4, 384), np.float32)]
    batch = make_batch(demos, tokens, [0], cfg, np.random.default_rng(0))
    assert torch.allclose(batch["progress"][0], torch.arange(1, n + 1) / n)
    model = build_policy(cfg)
    losses = batch_losses(model, batch)
    assert ("progress" in losses) == (arch == "seq2seq")
    if arch == "seq2seq":
        losses["progress"].backward()
        assert model.progress_head.weight.grad.abs().sum() > 0
        with torch.no_grad():
            pred = model.progress(model(batch["lang"], batch["lang_pad"],
                                        model.frames(batch["frames"])[0].unsqueeze(0),
                                        batch["prev"], batch["time_pad"]))
        assert pred.shape == (1, n) and bool(((pred > 0) & (pred < 1)).all())
