import itertools

import numpy as np
import pytest
import torch

from ecl_agent.matching import match, match_batch, mse_cost


def brute_force(cost: np.ndarray) -> float:
    k, l = cost.shape
    if k == 0 or l == 0:
        return 0.0
    if k >= l:
        return min(sum(cost[r, c] for c, r in enumerate(rows))
                   for rows in itertools.permutations(range(k), l))
    return min(sum(cost[r, c] for r, c in enumerate(cols))
               for cols in itertools.permutations(range(l), k))


def test_mse_cost_values_and_shape_errors():
    a = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    b = torch.tensor([[0.0, 2.0]])
    assert torch.allclose(mse_cost(a, b), torch.tensor([[2.0], [1.0]]))
    with pytest.raises(ValueError, match="share D"):
        mse_cost(a, torch.zeros(3, 3))


def test_recovers_a_permutation():
    target = torch.randn(4, 8, generator=torch.Generator().manual_seed(0))
    perm = [2, 0, 3, 1]
    rows, cols = match(target[perm] + 0.01, target)
    assert sorted(rows.tolist()) == [0, 1, 2, 3]
    assert [perm[r] for r in rows] == cols.tolist()


@pytest.mark.parametrize("k,l", [(2, 4), (5, 2), (3, 3), (1, 1)])
def test_optimal_for_unequal_sizes(k, l):
    g = torch.Generator().manual_seed(10 * k + l)
    pred, target = torch.randn(k, 3, generator=g), torch.randn(l, 3, generator=g)
    rows, cols = match(pred, target)
    assert len(rows) == min(k, l)
    assert len(set(rows.tolist())) == len(rows) and len(set(cols.tolist())) == len(cols)
    cost = mse_cost(pred, target).double().numpy()
    assert cost[rows, cols].sum() == pytest.approx(brute_force(cost), rel=1e-6)


@pytest.mark.parametrize("k,l", [(0, 3), (3, 0), (0, 0)])
def test_empty_sets_give_no_pairs(k, l):
    rows, cols = match(torch.zeros(k, 4), torch.zeros(l, 4))
    assert rows.shape == (0,) and cols.shape == (0,)


def test_batched_equals_single():
    g = torch.Generator().manual_seed(3)
    sizes = [(3, 1), (0, 2), (4, 4), (1, 3), (2, 0), (5, 2)]
    kmax, lmax, d = 5, 4, 6
    pred = torch.randn(len(sizes), kmax, d, generator=g)
    target = torch.randn(len(sizes), lmax, d, generator=g)
    pv = torch.zeros(len(sizes), kmax, dtype=torch.bool)
    tv = torch.zeros(len(sizes), lmax, dtype=torch.bool)
    for b, (k, l) in enumerate(sizes):
        pv[b, :k], tv[b, :l] = True, True
    batched = match_batch(pred, pv, target, tv)
    for b, (k, l) in enumerate(sizes):
        rows, cols = match(pred[b, :k], target[b, :l])
        assert batched[b][0].tolist() == rows.tolist()
        assert batched[b][1].tolist() == cols.tolist()


def test_batched_rejects_bad_masks():
    with pytest.raises(ValueError, match="masks"):
        match_batch(torch.zeros(2, 3, 4), torch.ones(2, 2, dtype=torch.bool),
                    torch.zeros(2, 1, 4), torch.ones(2, 1, dtype=torch.bool))


def test_match_costs_equals_match_batch_on_the_mse_cost():
    from ecl_agent.matching import match_costs
    g = torch.Generator().manual_seed(3)
    pred, target = torch.randn(3, 5, 4, generator=g), torch.randn(3, 2, 4, generator=g)
    pv = torch.tensor([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1], [0, 0, 0, 0, 0]], dtype=torch.bool)
    tv = torch.tensor([[1, 1], [1, 0], [1, 1]], dtype=torch.bool)
    cost = torch.cdist(pred, target).pow(2) / 4
    got = match_costs(cost, pv, tv)
    want = match_batch(pred, pv, target, tv)
    for (r1, c1), (r2, c2) in zip(got, want):
        assert r1.tolist() == r2.tolist() and c1.tolist() == c2.tolist()
    assert len(got[2][0]) == 0 and len(got[1][0]) == 1
    with pytest.raises(ValueError, match="cost"):
        match_costs(cost[0], pv, tv)
