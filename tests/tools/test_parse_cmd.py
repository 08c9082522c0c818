"""The parser's command-line glue: jsonl round trip, errors naming lines, bench, eval."""

import json

import pytest
import torch

from ecl_agent.parser import train_parser
from ecl_sim.tasks import TASK_KEYS
from tools import parse_cmd

EXAMPLES = [
    {"text": "put the apple on the counter",
     "task": {"task_type": "pick_and_place_simple", "object_target": "Apple",
              "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
              "object_sliced": False}},
    {"text": "chill a tomato and set it on the table",
     "task": {"task_type": "pick_cool_then_place_in_recep", "object_target": "Tomato",
              "parent_target": "DiningTable", "mrecep_target": None, "toggle_target": None,
              "object_sliced": False}},
]


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("parser_cli")
    train_parser(out, examples=EXAMPLES, steps=1, batch_size=2, train_layers=0, progress=False)
    return out


def _write(path, lines):
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_jsonl_round_trip(model_dir, tmp_path):
    texts = ["put the apple on the counter", "Stell den Apfel auf den Tisch", "x" * 10000]
    src = _write(tmp_path / "in.jsonl", [json.dumps({"instruction": t}) for t in texts] + [""])
    out = tmp_path / "out.jsonl"
    assert parse_cmd.main(["parse", "--model", str(model_dir), "--jsonl", str(src),
                           "--out", str(out)]) == 0
    records = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    assert [r["instruction"] for r in records] == texts
    for r in records:
        assert set(r) == {"instruction", *TASK_KEYS, "families", "program", "program_text",
                          "alternatives", "confidence"}
        assert 0.0 <= r["confidence"] <= 1.0


def test_single_instruction_prints_json(model_dir, capsys):
    assert parse_cmd.main(["parse", "--model", str(model_dir), "put the apple on the counter"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["program_text"] == "" or result["program_text"].startswith("1. ")


@pytest.mark.parametrize("line,why", [("{not json", "not JSON"),
                                      ('{"text": "put it"}', "instruction"),
                                      ('{"instruction": "  "}', "non-empty"),
                                      ('["put the apple"]', "instruction")])
def test_malformed_line_is_an_error_naming_it(model_dir, tmp_path, capsys, line, why):
    src = _write(tmp_path / "in.jsonl", [json.dumps({"instruction": "put an apple away"}), "",
                                         line])
    out = tmp_path / "out.jsonl"
    assert parse_cmd.main(["parse", "--model", str(model_dir), "--jsonl", str(src),
                           "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{src}:3:" in err and why in err
    assert not out.exists()


def test_parse_argument_errors(model_dir, tmp_path, capsys):
    assert parse_cmd.main(["parse", "--model", str(model_dir)]) == 2
    assert parse_cmd.main(["parse", "--model", str(model_dir), "--jsonl", "x.jsonl"]) == 2
    assert parse_cmd.main(["parse", "--model", str(tmp_path / "none"), "put it away"]) == 2
    assert "no such checkpoint" in capsys.readouterr().err


def test_bench_and_eval_report_their_figures(model_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(parse_cmd, "held_out_examples", lambda model, n, split="valid_unseen": EXAMPLES[:n])
    args = parse_cmd.build_parser().parse_args(
        ["bench", "--model", str(model_dir), "--n", "2", "--single", "2", "--batch-size", "2"])
    bench = parse_cmd.run_bench(args)
    assert bench["single_ms"] > 0 and bench["batched_ms"] > 0
    assert bench["ratio_single_over_batched"] == pytest.approx(
        bench["single_ms"] / bench["batched_ms"], rel=0.05)
    assert "single/batched" in capsys.readouterr().out

    human = tmp_path / "human.json"
    human.write_text(json.dumps([{
        "task_type": "pick_and_place_simple",
        "action_sequence": "1. GotoLocation(apple), 2. PickupObject(apple), "
                           "3. GotoLocation(countertop), 4. PutObject(apple,countertop)",
        "human_instructions": ["apple onto the counter"], "refined": "Put an apple on it.",
        "paraphrases": []}]))
    report_path = tmp_path / "report.json"
    args = parse_cmd.build_parser().parse_args(
        ["eval", "--model", str(model_dir), "--heldout", "2", "--human", str(human),
         "--report", str(report_path)])
    report = parse_cmd.run_eval(args)
    assert report["heldout_valid_unseen"]["n"] == 2
    assert report["human_tasks"] == 1 and report["human_skipped_tasks"] == 0
    assert report["human_human"]["n"] == 1 and report["human_refined"]["n"] == 1
    assert json.loads(report_path.read_text())["human_human"]["n"] == 1
    held = report["heldout_valid_unseen"]
    assert held["exact_match"] <= held["exact_match_family"]  # both figures, the rule's higher
    out = capsys.readouterr().out
    assert "strict / family rule" in out and "n_family_parses" not in out


def test_train_flags_for_paraphrase_and_conventions_and_eval_flags_for_neighbours():
    from ecl_agent.parser import TrainConfig
    p = parse_cmd.build_parser()
    args = p.parse_args(["train", "--out", "x"])
    assert args.paraphrase_rate == TrainConfig().paraphrase_rate == 0.0
    assert args.conventions is None  # the default: parser_data.TRAIN_CONVENTIONS
    args = p.parse_args(["train", "--out", "x", "--paraphrase-rate", "0.5", "--no-conventions"])
    assert args.paraphrase_rate == 0.5 and args.conventions is False
    args = p.parse_args(["eval", "--model", "m", "--neighbour-fallback", "--neighbours"])
    assert args.neighbour_fallback and args.neighbours
    assert p.parse_args(["eval", "--model", "m"]).neighbour_fallback is False
