"""Per-voxel fusion rules: the paper's Bayesian update and the max ablation."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent import fusion


def one_hot(k: int, K: int = 4, p: float = 1.0) -> np.ndarray:
    """A vector with p on class k and the rest spread evenly."""
    v = np.full(K, (1 - p) / (K - 1))
    v[k] = p
    return v[None]


@pytest.mark.parametrize("rule", fusion.RULES)
def test_sigma_shrinks_monotonically(rule):
    rng = np.random.default_rng(0)
    p, s = one_hot(0), np.array([0.3])
    history, observed = [s[0]], []
    for _ in range(20):
        observed.append(rng.uniform(0.05, 1.0, 1))
        p, s = fusion.fuse(rule, p, s, fusion.normalise(rng.random((1, 4))), observed[-1])
        history.append(s[0])
    assert np.all(np.diff(history) < 0)
    assert history[-1] < min(observed)  # better than the best single observation


@pytest.mark.parametrize("rule", fusion.RULES)
def test_probabilities_stay_normalised(rule):
    rng = np.random.default_rng(1)
    p, s = fusion.normalise(rng.random((50, 6))), rng.uniform(0.01, 1, 50)
    for _ in range(30):
        p, s = fusion.fuse(rule, p, s, fusion.normalise(rng.random((50, 6))),
                           rng.uniform(0.01, 1, 50))
        assert np.all(p >= 0)
        np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)


def test_matches_the_papers_formula():
    p_m, s_m, p_s, s_s = one_hot(0, p=0.9), np.array([0.2]), one_hot(1, p=0.7), np.array([0.1])
    p, s = fusion.bayes_fuse(p_m, s_m, p_s, s_s)
    expected = (0.01 * p_m + 0.04 * p_s) / 0.05
    np.testing.assert_allclose(p, expected)
    np.testing.assert_allclose(s, (0.1 ** -2 + 0.2 ** -2) ** -0.5)


def test_more_certain_source_dominates():
    p, _ = fusion.bayes_fuse(one_hot(0), np.array([1.0]), one_hot(1), np.array([0.01]))
    assert p[0, 1] > 0.999
    p, _ = fusion.bayes_fuse(one_hot(0), np.array([0.01]), one_hot(1), np.array([1.0]))
    assert p[0, 0] > 0.999


def test_wrong_early_label_overturned_by_bayes_but_not_by_max():
    early, later = one_hot(0, p=0.9), one_hot(2, p=0.6)  # confident mistake, then evidence
    results = {}
    for rule in fusion.RULES:
        p, s = early, np.array([0.1])
        for _ in range(5):
            p, s = fusion.fuse(rule, p, s, later, np.array([0.1]))
        results[rule] = int(p.argmax())
    assert results == {"bayes": 2, "max": 0}


def test_max_keeps_the_more_confident_row():
    p, _ = fusion.max_fuse(np.vstack([one_hot(0, p=0.5), one_hot(0, p=0.9)]), np.ones(2),
                           np.vstack([one_hot(1, p=0.8), one_hot(1, p=0.8)]), np.ones(2))
    assert p.argmax(axis=1).tolist() == [1, 0]


def test_combine_equals_sequential_bayes():
    rng = np.random.default_rng(2)
    table = fusion.normalise(rng.random((5, 4)))
    group = np.array([0, 0, 1, 0, 2, 1, 2, 2, 2])
    label = rng.integers(0, 5, group.size)
    sigma = rng.uniform(0.05, 0.5, group.size)
    p, s = fusion.combine_observations("bayes", group, 3, label, table, sigma)
    for g in range(3):
        idx = np.flatnonzero(group == g)
        pg, sg = table[label[idx[0]]][None], sigma[idx[:1]]
        for k in idx[1:]:
            pg, sg = fusion.bayes_fuse(pg, sg, table[label[k]][None], sigma[k:k + 1])
        np.testing.assert_allclose(p[g], pg[0], atol=1e-6)
        np.testing.assert_allclose(s[g], sg[0], rtol=1e-6)


def test_combine_max_picks_most_confident_point():
    table = np.vstack([one_hot(0, p=0.6), one_hot(1, p=0.95), one_hot(2, p=0.7)])
    p, _ = fusion.combine_observations("max", np.array([0, 0, 0, 1]), 2, np.array([0, 1, 2, 0]),
                                       table, np.full(4, 0.1))
    assert p.argmax(axis=1).tolist() == [1, 0]


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="sigma must be > 0"):
        fusion.bayes_fuse(one_hot(0), np.array([0.0]), one_hot(1), np.array([0.1]))
    with pytest.raises(ValueError, match="observation"):
        fusion.bayes_fuse(one_hot(0), np.array([0.1]), one_hot(1), np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match="fusion rule"):
        fusion.fuse("mean", one_hot(0), np.array([0.1]), one_hot(1), np.array([0.1]))


def test_normalise_handles_zero_rows():
    p = fusion.normalise(np.array([[0.0, 0.0], [1.0, 3.0]]))
    np.testing.assert_allclose(p, [[0.5, 0.5], [0.25, 0.75]])
