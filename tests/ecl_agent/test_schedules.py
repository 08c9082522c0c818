import pytest
import torch

from ecl_agent.schedules import one_cycle


def lrs(total: int, pct: float = 0.05) -> list[float]:
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.AdamW([p], lr=1e-3)
    sched = one_cycle(opt, 1e-3, total, pct)
    out = []
    for _ in range(total):
        out.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    return out


@pytest.mark.parametrize("total", [1, 2, 3, 19, 20, 21, 40, 41])
def test_every_run_length_gets_a_schedule_that_peaks_at_max_lr(total):
    """20 steps at 5 % warm-up divided by zero in torch (ecl train proposals --steps 20)."""
    out = lrs(total)
    assert len(out) == total and 0.5e-3 <= max(out) <= 1e-3 + 1e-12
    assert all(v > 0 for v in out)


def test_where_torch_works_the_schedule_is_torchs():
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.AdamW([p], lr=1e-3)
    ref = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=1e-3, total_steps=100, pct_start=0.05)
    want = []
    for _ in range(100):
        want.append(opt.param_groups[0]["lr"])
        opt.step()
        ref.step()
    assert lrs(100) == want
    with pytest.raises(ValueError, match="total_steps"):
        one_cycle(opt, 1e-3, 0)
