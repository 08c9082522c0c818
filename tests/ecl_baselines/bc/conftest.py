"""One real demonstration at 64 px (generated once per module that asks for it) and a
small policy configuration that overfits it in seconds."""

from __future__ import annotations

import pytest

from ecl_baselines.bc.config import BCConfig

SIZE = 64


def tiny_config(**kw) -> BCConfig:
    base = dict(widths=(8, 16, 32, 64), d_model=64, heads=4, layers=1, ff_dim=128,
                pointer_dim=32, dropout=0.0, jitter=0.0, batch=1, lr=3e-3, steps=120,
                checkpoint_every=1000)
    return BCConfig(**{**base, **kw})


@pytest.fixture(scope="session")
def one_demo(tmp_path_factory):
    from ecl_sim.generate import generate
    root = tmp_path_factory.mktemp("bc_one_demo")
    generate("train", 1, root, workers=0, width=SIZE, height=SIZE, progress=False)
    return root
