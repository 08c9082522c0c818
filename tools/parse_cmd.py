"""Command-line glue for the instruction parser (:mod:`ecl_agent.parser`).

Subcommands (``python -m tools.parse_cmd <cmd> ...``; the ``ecl`` CLI wires the same
``add_*_arguments`` / ``run_*`` pairs as ``ecl train parser``, ``ecl parse``,
``ecl bench parser`` and ``ecl eval parser``):

* ``train --out RUN_DIR [--data DIR] [--steps N]``: fine-tune and save
  ``RUN_DIR/parser.pt`` (resumes from it). ``--data`` is accepted for symmetry with the
  other trainers and ignored: the parser trains on grammar-generated instructions for
  train-split scene tasks, not on demonstrations.
* ``parse --model RUN_DIR "text"``: print the parse as JSON.
  ``parse --model RUN_DIR --jsonl IN --out OUT``: one ``{"instruction": str}`` object
  per input line (blank lines are skipped); one result per line out, with
  ``instruction`` and the parse keys. The whole input is checked first: a malformed
  line is an error naming ``IN:<line number>`` and nothing is written.
* ``bench --model RUN_DIR``: milliseconds per instruction, one at a time and batched,
  with their ratio, measured in the same run.
* ``eval --model RUN_DIR [--split valid_unseen|test_unseen]``: exact match on generated
  held-out phrasings (valid_unseen unless test_unseen is named) and
  on the human ALFRED set (crowd instructions, refined, paraphrases), with skip counts;
  each strict and under the family rule (:func:`ecl_agent.parser_eval.right_by_family`), and
  on the held-out sentences with and without unseen-only words, and per such word.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from ecl_sim.files import write_text_atomic


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=1, sort_keys=True))


def _threads() -> None:
    import torch
    torch.set_num_threads(int(os.environ.get("ECL_THREADS", "1")))


# --- train --------------------------------------------------------------------------------

def add_train_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None,
                   help="accepted and ignored: the parser trains on generated instructions")
    p.add_argument("--out", required=True, help="run directory (parser.pt, cache/)")
    p.add_argument("--steps", type=int, default=450)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--examples", type=int, default=None,
                   help="generated training instructions (default 20000)")
    p.add_argument("--catalog-share", type=float, default=None,
                   help="share of training instructions for catalog tasks no train scene "
                        "makes feasible (default 0.25)")
    p.add_argument("--train-layers", type=int, default=2)
    p.add_argument("--mask-rate", type=float, default=0.15,
                   help="share of word pieces masked in training (augmentation)")
    p.add_argument("--mask-words", action="store_true",
                   help="mask whole words (every piece of a chosen word) instead of pieces")
    p.add_argument("--batch-size", type=int, default=32)
    _add_field_flags(p, ("paraphrase_rate",))
    p.add_argument("--conventions", action=argparse.BooleanOptionalAction, default=None,
                   help="phrase the training instructions with the human conventions of "
                        "ecl_sim.language_conventions (default on)")
    p.add_argument("--no-progress", action="store_true")


def _add_field_flags(p: argparse.ArgumentParser, names: tuple[str, ...]) -> None:
    """One flag per named :class:`~ecl_agent.parser.TrainConfig` field, its type, help
    and default taken from the field."""
    import dataclasses

    from ecl_agent.parser import TrainConfig
    from tools.config_flags import flag
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    for name in names:
        default = fields[name].default
        p.add_argument(flag(name), type=type(default), default=default,
                       help=f"{fields[name].metadata.get('help', '')} (default {default})")


def run_train(args) -> dict:
    from ecl_agent.parser import train_parser
    from ecl_agent.parser_data import cached_examples
    _threads()
    from ecl_agent.parser_data import TRAIN_CONVENTIONS
    conventions = TRAIN_CONVENTIONS if args.conventions is None else args.conventions
    examples = None
    if args.examples is not None or args.catalog_share is not None:
        from ecl_agent.parser_data import DEFAULT_TRAIN_EXAMPLES, TRAIN_CATALOG_SHARE
        share = TRAIN_CATALOG_SHARE if args.catalog_share is None else args.catalog_share
        examples = cached_examples(Path(args.out) / "cache", "train",
                                   args.examples or DEFAULT_TRAIN_EXAMPLES,
                                   progress=not args.no_progress, catalog_share=share,
                                   conventions=conventions)
    summary = train_parser(args.out, examples=examples, steps=args.steps, seed=args.seed,
                           progress=not args.no_progress, train_layers=args.train_layers,
                           batch_size=args.batch_size, mask_rate=args.mask_rate,
                           mask_words=args.mask_words, paraphrase_rate=args.paraphrase_rate,
                           conventions=conventions)
    _print_json(summary)
    return summary


# --- parse --------------------------------------------------------------------------------

def add_parse_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="run directory holding parser.pt")
    p.add_argument("text", nargs="?", help="one instruction")
    p.add_argument("--jsonl", help='input file, one {"instruction": "..."} per line')
    p.add_argument("--out", help="output .jsonl (with --jsonl)")
    p.add_argument("--knife", default="Knife", help="knife class for sliced programs")


def read_instructions(path: str | Path) -> list[str]:
    """The instructions of a jsonl file; ValueError names ``path:line`` of a bad line."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--jsonl: no such file {path}")
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}:{n}: not JSON ({e.msg})") from None
        text = record.get("instruction") if isinstance(record, dict) else None
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f'{path}:{n}: expected {{"instruction": "<non-empty text>"}}')
        out.append(text)
    return out


def write_jsonl(path: str | Path, records: list[dict]) -> Path:
    """Write one JSON object per line, atomically (temporary file renamed into place)."""
    return write_text_atomic(path, "".join(json.dumps(r, ensure_ascii=False) + "\n"
                                           for r in records))


def run_parse(args) -> dict | list:
    from ecl_agent.parser import ParserModel
    _threads()
    if (args.text is None) == (args.jsonl is None):
        raise ValueError("parse: give either one instruction or --jsonl IN --out OUT")
    if args.jsonl and not args.out:
        raise ValueError("parse: --jsonl needs --out")
    texts = read_instructions(args.jsonl) if args.jsonl else [args.text]
    if not args.jsonl and not args.text.strip():
        raise ValueError("parse: empty instruction")
    model = ParserModel.load(args.model)
    results = model.parse_batch(texts, knife=args.knife) if texts else []
    if not args.jsonl:
        _print_json(results[0])
        return results[0]
    write_jsonl(args.out, [{"instruction": t, **r} for t, r in zip(texts, results)])
    summary = {"in": args.jsonl, "out": args.out, "instructions": len(texts)}
    _print_json(summary)
    return summary


# --- bench --------------------------------------------------------------------------------

def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True)
    p.add_argument("--n", type=int, default=256, help="instructions to time batched")
    p.add_argument("--single", type=int, default=64, help="instructions to time one by one")
    p.add_argument("--batch-size", type=int, default=32)
    _add_fallback_flag(p)
    p.add_argument("--json", action="store_true")


def _add_fallback_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--neighbour-fallback", action=argparse.BooleanOptionalAction, default=False,
                   help="rewrite words outside the training vocabulary to the seen word the "
                        "pretrained encoder surely places nearest (ecl_agent.neighbours) "
                        "before parsing (default off)")


HELD_OUT_SPLITS = ("valid_unseen", "test_unseen")  # generated with the unseen phrasings


def held_out_examples(model_dir: str | Path, n: int, split: str = "valid_unseen") -> list[dict]:
    """``n`` generated examples of ``split``'s scenes and phrasings, cached in
    ``<model_dir>/cache``."""
    from ecl_agent.parser_data import cached_examples
    return cached_examples(Path(model_dir) / "cache", split, n)


def run_bench(args) -> dict:
    import torch

    from ecl_agent.parser import ParserModel
    _threads()
    model = ParserModel.load(args.model, neighbours=args.neighbour_fallback)
    texts = [e["text"] for e in held_out_examples(args.model, max(args.n, args.single))]
    singles, batch = texts[:args.single], texts[:args.n]
    model.parse_batch(texts[:args.batch_size], batch_size=args.batch_size)  # warm-up
    t = time.perf_counter()
    for text in singles:
        model.parse(text)
    single = (time.perf_counter() - t) * 1000 / len(singles)
    t = time.perf_counter()
    model.parse_batch(batch, batch_size=args.batch_size)
    batched = (time.perf_counter() - t) * 1000 / len(batch)
    result = {"single_ms": round(single, 2), "batched_ms": round(batched, 2),
              "batch_size": args.batch_size,
              "ratio_single_over_batched": round(single / batched, 2),
              "threads": torch.get_num_threads(), "n_single": len(singles), "n_batched": len(batch)}
    if args.json:
        _print_json(result)
    else:
        print(f"parser latency on CPU ({result['threads']} thread(s)): "
              f"single {single:.2f} ms/instruction, batched (x{args.batch_size}) "
              f"{batched:.2f} ms/instruction, single/batched = {single / batched:.2f}x")
    return result


# --- eval ---------------------------------------------------------------------------------

def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True)
    p.add_argument("--heldout", type=int, default=2000,
                   help="generated held-out instructions")
    p.add_argument("--split", choices=HELD_OUT_SPLITS, default="valid_unseen",
                   help="scenes and phrasings of the generated held-out set (choose on "
                        "valid_unseen; test_unseen only when named)")
    p.add_argument("--human", default=None, help="human set JSON (default: the shared one)")
    p.add_argument("--report", default=None, help="write the full report (failures) here")
    _add_fallback_flag(p)
    p.add_argument("--neighbours", action="store_true",
                   help="also print what the pretrained encoder knows: the nearest seen "
                        "phrase of every unseen-only noun phrase, its cosine and margin")
    p.add_argument("--json", action="store_true")


def _summary(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "failures"}


def run_eval(args) -> dict:
    from ecl_agent.parser import ParserModel
    from ecl_agent.parser_eval import evaluate
    from ecl_agent.parser_data import HUMAN_SOURCES, load_human_set
    from ecl_sim.language_coverage import human_set_path
    _threads()
    model = ParserModel.load(args.model, neighbours=args.neighbour_fallback)
    heldout = held_out_examples(args.model, args.heldout, args.split)
    from ecl_sim.language import UNSEEN_ONLY_TERMS
    held_key = f"heldout_{args.split}"
    report = {held_key: evaluate(model, heldout, terms=UNSEEN_ONLY_TERMS)}
    human_path = Path(args.human) if args.human else human_set_path()
    if human_path.is_file():
        examples, skipped = load_human_set(human_path)
        report["human_skipped_tasks"] = sum(skipped.values())
        report["human_skip_reasons"] = dict(skipped.most_common())
        report["human_tasks"] = len({e["entry"] for e in examples})
        for src in HUMAN_SOURCES:
            subset = [e for e in examples if e["source"] == src]
            if subset:
                report[f"human_{src}"] = evaluate(model, subset, max_failures=10_000)
    if args.neighbours:
        report["neighbours"] = _neighbours(model)
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(report, indent=1))
    brief = {k: (_summary(v) if isinstance(v, dict) and "failures" in v else v)
             for k, v in report.items()}
    if args.json:
        _print_json(brief)
    else:
        print(f"{'':24s} {'':7s}  exact match: strict / family rule "
              "(a family is right where the sentence does not name the class)")
        for k, v in brief.items():
            if isinstance(v, dict) and "exact_match" in v:
                print(f"{k:24s} n={v['n']:5d}  {v['exact_match']:.4f} / "
                      f"{v['exact_match_family']:.4f}  ({v['n_family_parses']} parses "
                      "with a family)")
        held = brief[held_key]
        for part in ("with", "without"):
            if held.get(f"exact_match_{part}_terms") is not None:
                print(f"heldout {part} unseen-only terms n={held[f'n_{part}_terms']:5d}  "
                      f"{held[f'exact_match_{part}_terms']:.4f} / "
                      f"{held[f'exact_match_{part}_terms_family']:.4f}")
        for term, v in sorted(held.get("per_term", {}).items(), key=lambda kv: kv[1]["exact_match"]):
            print(f"  unseen-only {term!r:24s} n={v['n']:4d}  {v['exact_match']:.3f} / "
                  f"{v['exact_match_family']:.3f}")
        if "human_tasks" in brief:
            print(f"human set: {brief['human_tasks']} tasks used, "
                  f"{brief['human_skipped_tasks']} skipped (classes or rules the catalog lacks)")
        if "neighbours" in brief:
            _print_neighbours(brief["neighbours"])
    return report


def _neighbours(model) -> list[dict]:
    """The nearest seen entry of every unseen-only noun phrase in the pretrained encoder
    (:func:`ecl_agent.neighbours.neighbour_table`)."""
    from ecl_agent.language_model import load_encoder
    from ecl_agent.neighbours import SeenWords, neighbour_table
    return neighbour_table(SeenWords(load_encoder(model.config.model_name)))


def _print_neighbours(rows: list[dict]) -> None:
    from ecl_agent.neighbours import MARGIN, SIMILARITY
    right = sum(r["right"] for r in rows)
    sure = [r for r in rows if r["sure"]]
    print(f"pretrained encoder: nearest seen phrase of {len(rows)} unseen-only phrases: "
          f"{right} of the right class; {len(sure)} sure (cosine >= {SIMILARITY}, margin >= "
          f"{MARGIN}), {sum(r['right'] for r in sure)} of them right")
    for r in sorted(rows, key=lambda r: (r["right"], r["similarity"])):
        print(f"  {r['phrase']!r:22s} {r['truth']:16s} -> {r['nearest']!r:22s} "
              f"{r['sense']:16s} cos {r['similarity']:.3f} margin {r['margin']:.3f}"
              f"{'' if r['right'] else '  WRONG'}{'  sure' if r['sure'] else ''}")


# --- entry point --------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m tools.parse_cmd",
                                 description="ECL instruction parser")
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, add, run in (("train", add_train_arguments, run_train),
                           ("parse", add_parse_arguments, run_parse),
                           ("bench", add_bench_arguments, run_bench),
                           ("eval", add_eval_arguments, run_eval)):
        p = sub.add_parser(name)
        add(p)
        p.set_defaults(func=run)
    return ap


def main(argv: list[str] | None = None) -> int:
    from ecl_agent.checkpoint import CheckpointError
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ValueError, FileNotFoundError, CheckpointError) as e:
        print(f"parse_cmd: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
