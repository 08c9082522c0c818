"""The results plots: one PNG per split, success on a 0-100 % axis, short labels."""

from __future__ import annotations

from ecl_sim import report
from ecl_sim.tasks import TASK_TYPES


def test_every_split_gets_a_plot_with_a_full_percent_axis(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seen = []
    real = plt.close

    def keep_limits(fig):
        seen.append([ax.get_ylim() for ax in fig.axes])
        real(fig)
    monkeypatch.setattr(plt, "close", keep_limits)
    by = {"pick_and_place_simple": {"SR": 0.25}}
    results = {"ecl": {"valid_seen": {"by_task_type": by, "error_modes": {"grounding": 3}},
                       "valid_unseen": {"by_task_type": by, "error_modes": {}}},
               "noop": {"valid_seen": {"by_task_type": {}, "error_modes": {"others": 4}}}}
    paths = report.plot(results, tmp_path)
    assert sorted(p.name for p in paths) == ["valid_seen.png", "valid_unseen.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert all(limits[0] == (0.0, 100.0) for limits in seen)   # SR axis, even at 25 %
    assert set(report.TASK_LABELS) == set(TASK_TYPES)
    assert max(len(v) for v in report.TASK_LABELS.values()) <= 14
