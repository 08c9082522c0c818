"""``ecl evaluate``: closed-loop evaluation sweeps of any agent on benchmark splits.

Per-episode JSON records go to ``OUT/<agent>/<split>/NNNN.json`` (a rerun skips what is
done), summaries to ``OUT/<agent>/summary_<split>.json``, and every run merges its
metrics into ``OUT/results.json`` (agent -> split -> metrics), ``OUT/results.md`` (the
paper's Table 1, per task type, error modes) and ``OUT/plots/``.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from ecl_sim.splits import SPLITS

DEFAULT_SPLITS = ("valid_seen", "valid_unseen")  # choose on valid; test only when named


def add_arguments(p) -> None:
    from ecl_agent.registry import AGENTS
    p.add_argument("--agent", required=True, choices=list(AGENTS))
    p.add_argument("--split", action="append", choices=list(SPLITS),
                   help="split to evaluate (repeatable; default: valid_seen and "
                        "valid_unseen -- test splits only when named)")
    p.add_argument("--episodes", type=int, default=20, help="episodes 0..N-1 per split")
    p.add_argument("--workers", type=int, default=2, help="worker processes (0: in-process)")
    p.add_argument("--out", required=True, help="results directory")
    p.add_argument("--models", default=None, help="models directory (ecl train all --out)")
    p.add_argument("--fusion", choices=["bayes", "max"], default="bayes",
                   help="map fusion rule (max: the paper's ablation)")
    p.add_argument("--name", default=None, help="name in the results (default: the agent)")
    p.add_argument("--record", action="store_true", help="write a Rerun .rrd per episode")
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--size", type=int, default=160, help="camera width = height")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> dict:
    from ecl_agent.registry import make_agent, model_dirs, require_models, training_signal
    from ecl_sim import report
    from ecl_sim.evaluation import evaluate
    from ecl_sim.provenance import provenance

    out = Path(args.out)
    name = args.name or (args.agent if args.fusion == "bayes" else f"{args.agent}-{args.fusion}")
    factory = functools.partial(make_agent, args.agent, args.models, args.fusion)
    require_models(args.agent, args.models)  # fail now, naming what is missing
    splits = args.split or list(DEFAULT_SPLITS)
    prov = provenance(splits, model_dirs(args.agent, args.models),
                      run={"agent": args.agent, "fusion": args.fusion, "size": args.size,
                           "training": training_signal(args.agent, args.models)})
    results = {}
    printed = []
    for split in splits:
        s = evaluate(factory, split, args.episodes, out / name, workers=args.workers,
                     executor=args.executor, record=args.record,
                     progress=not (args.no_progress or args.json),
                     width=args.size, height=args.size, provenance=prov)
        results = report.merge_results(out / "results.json", name, split, s)
        printed.append({"agent": name, "split": split, "episodes": s["episodes"],
                        **{k: s[k] for k in ("SR", "GC", "PLWSR", "PLWGC", "strict_SR",
                                             "by_task_type", "error_modes", "crashed",
                                             "unavailable", "failed_runs")}})
    (out / "results.md").write_text(report.markdown(results))
    report.plot(results, out / "plots")
    if args.json:
        for p in printed:
            print(json.dumps(p, sort_keys=True))
    else:
        print(report.table1(results))
        print(f"episodes: {out / name}; table: {out / 'results.md'}; plots: {out / 'plots'}")
    return printed[-1] if len(printed) == 1 else {"runs": printed}
