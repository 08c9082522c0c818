"""The reasoning table `ecl paper` appends: one row per answerer with its supervision,
exist / count per split, a dash where an answerer has no result."""

import json

from tools.paper_reasoning import reasoning_table


def test_reasoning_table_reads_the_summaries(tmp_path):
    rows = [{"agent": "ecl", "split": "test_seen", "exist_acc": 0.75, "count_acc": 0.325,
             "n_exist": 40, "n_count": 40},
            {"agent": "random", "split": "test_seen", "exist_acc": 0.5, "count_acc": None,
             "n_exist": 40, "n_count": 40}]
    (tmp_path / "summary_test_seen.json").write_text(json.dumps(rows))
    (tmp_path / "summary_test_unseen.json").write_text(json.dumps(
        [dict(rows[0], split="test_unseen", exist_acc=0.6)]))
    table = reasoning_table(tmp_path, ["test_seen", "test_unseen"]).splitlines()
    assert table[0].split(" | ")[2:] == ["exist test_seen", "count test_seen",
                                         "exist test_unseen", "count test_unseen"]
    ecl = next(line for line in table if line.startswith("ecl |"))
    assert ecl.split(" | ")[2:] == ["75.0", "32.5", "60.0", "32.5"]
    rnd = next(line for line in table if line.startswith("random |"))
    assert rnd.split(" | ")[2:] == ["50.0", "–", "–", "–"]
    video = next(line for line in table if line.startswith("video |"))
    assert "supervised" in video and video.endswith("– | – | – | –")
    assert "40 / 40" in table[-1] and "valid_seen" in table[-1]
