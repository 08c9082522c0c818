"""``ecl evaluate-reasoning``: concept reasoning (exist / count questions, the paper's
Table 3) for several answerers on the same fixed exploration frames.

    ecl evaluate-reasoning --models M --split valid_seen --questions 40 --out D --calibrate
    ecl evaluate-reasoning --models M --split valid_unseen --questions 40 --out D --json

Questions: :func:`ecl_sim.questions.first_questions`; frames: one fixed exploration per
scene (:mod:`ecl_sim.exploration`), cached under ``--cache`` (default ``D/frames``).
Answerers (``--agent``, repeatable; default all):

* ``ecl``: the map of the models' learned perception (:mod:`ecl_agent.reasoning`);
* ``ecl-oracle``: the same map from ground-truth depth and segmentation (upper bound);
* ``video``: the supervised video baseline in ``M/video`` (``ecl train video``);
* ``random``: answers drawn from the train split's answer prior, seeded per question.

Each answer is one JSON record ``D/<agent>/<split>/NNNN.json`` (resumed; a record of
another question, questions version, exploration or trained models is refused, naming
the file). The
map answerers' records keep the map's evidence, so their thresholds are applied at the
end: ``--calibrate`` chooses them on this split (valid splits only) and writes
``D/calibration.json``; other runs read it (else the defaults, reported as such).
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

AGENTS = ("ecl", "ecl-oracle", "video", "random")
MAP_AGENTS = ("ecl", "ecl-oracle")
CALIBRATION_FILE = "calibration.json"
CALIBRATION_SPLITS = ("valid_seen", "valid_unseen")


def add_arguments(p) -> None:
    from ecl_sim.exploration import SIZE, STEPS
    from ecl_sim.splits import SPLITS
    p.add_argument("--models", default=None, help="models directory (ecl train all --out; "
                   "video: ecl train video --out)")
    p.add_argument("--split", required=True, choices=list(SPLITS))
    p.add_argument("--questions", type=int, default=40, help="the split's first N questions")
    p.add_argument("--out", required=True, help="results directory")
    p.add_argument("--agent", action="append", choices=list(AGENTS),
                   help=f"answerer (repeatable; default: {', '.join(AGENTS)})")
    p.add_argument("--cache", "--frames", dest="cache", default=None,
                   help="exploration cache (default OUT/frames; ecl train video's --cache)")
    p.add_argument("--steps", type=int, default=STEPS, help="exploration actions per scene")
    p.add_argument("--size", type=int, default=SIZE, help="camera width = height")
    p.add_argument("--calibrate", action="store_true", help="choose the map answerers' "
                   f"thresholds on this split (one of {', '.join(CALIBRATION_SPLITS)}) and "
                   f"store them in OUT/{CALIBRATION_FILE}")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--json", action="store_true", help="one JSON line per agent")
    p.add_argument("--no-progress", action="store_true")


def _say(args, text: str) -> None:
    if not args.no_progress:
        print(text, file=sys.stderr, flush=True)


# --- records --------------------------------------------------------------------------

def models_id(agent: str, models) -> str | None:
    """A fingerprint of the trained modules ``agent`` answers with (the sha256 of their
    directories' hashes), or None for the answerers that load none."""
    import hashlib

    from ecl_agent.registry import CONCEPTS_DIR, DEPTH_DIR, ENCODER_DIR
    from ecl_sim.provenance import directory_hash
    if agent == "ecl":
        subs = [DEPTH_DIR["ecl"], "proposals", CONCEPTS_DIR["ecl"]]
        subs += [ENCODER_DIR] if (Path(models) / ENCODER_DIR).is_dir() else []
    elif agent == "video":
        subs = ["video"]
    else:
        return None
    joined = "".join(f"{sub}:{directory_hash(Path(models) / sub)}\n" for sub in subs)
    return hashlib.sha256(joined.encode()).hexdigest()[:16]


def _identity(q, args, models: str | None) -> dict:
    """What a record must agree on to be reused (``models``: :func:`models_id`)."""
    from ecl_sim.exploration import EXPLORATION_VERSION
    from ecl_sim.questions import QUESTIONS_VERSION
    return {"qid": q.qid, "text": q.text, "questions_version": QUESTIONS_VERSION,
            "exploration_version": EXPLORATION_VERSION, "steps": int(args.steps),
            "size": int(args.size), "models": models}


def _record_path(out: Path, agent: str, split: str, k: int) -> Path:
    return out / agent / split / f"{k:04d}.json"


def _read_record(path: Path, identity: dict) -> dict | None:
    if not path.is_file():
        return None
    try:
        rec = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None  # a kill cannot leave one (atomic writes); a hand edit can: redo it
    differs = [k for k, v in identity.items() if rec.get(k) != v]
    if differs:
        raise ValueError(f"{path}: recorded for another run ({', '.join(differs)} differ: "
                         f"{', '.join(f'{k}={rec.get(k)!r}' for k in differs)}); use "
                         f"another --out")
    return rec


def _write_record(path: Path, rec: dict) -> None:
    from ecl_sim.files import write_text_atomic
    write_text_atomic(path, json.dumps(rec, sort_keys=True) + "\n")


# --- answerers ------------------------------------------------------------------------

def _map_answerer(agent: str, models):
    """(perception, oracle, floor_ratio) of a map answerer."""
    from ecl_agent.registry import floor_ratio, load_perception
    perception = load_perception(agent, Path(models) if models else None)
    return perception, agent == "ecl-oracle", floor_ratio(perception)


def _answer_scene_map(answerer, exploration_path, questions) -> list[dict]:
    from ecl_agent.reasoning import build_map, evidence
    from ecl_sim import exploration as ex
    perception, oracle, ratio = answerer
    m = build_map(ex.load(exploration_path, oracle=oracle), perception, oracle=oracle,
                  floor_ratio=ratio)
    return [{"evidence": evidence(m, q.cls)} for q in questions]


def answer_prior(split: str = "train") -> dict:
    """The answer prior of ``split``'s questions: P(yes), and P(count bin)."""
    from ecl_sim.questions import COUNT_ANSWERS, split_questions
    qs = split_questions(split)
    exist = [q.answer for q in qs if q.kind == "exist"]
    count = Counter(q.answer for q in qs if q.kind == "count")
    n = max(1, sum(count.values()))
    return {"yes": exist.count("yes") / max(1, len(exist)),
            "count": [count[b] / n for b in COUNT_ANSWERS]}


def random_answer(q, prior: dict) -> str:
    """An answer drawn from ``prior``, seeded by the question alone."""
    from ecl_sim.episodes import derive_seed
    from ecl_sim.questions import COUNT_ANSWERS
    rng = np.random.default_rng(derive_seed("ecl-reasoning-random", q.qid))
    if q.kind == "exist":
        return "yes" if rng.random() < prior["yes"] else "no"
    return COUNT_ANSWERS[int(rng.choice(len(COUNT_ANSWERS), p=prior["count"]))]


def _video_dir(models) -> Path | None:
    from ecl_baselines.video.checkpoint import checkpoint_path
    if models is None:
        return None
    d = Path(models) / "video"
    return d if checkpoint_path(d).is_file() else None


# --- the sweep ------------------------------------------------------------------------

def _agents(args) -> list[str]:
    agents = list(dict.fromkeys(args.agent or AGENTS))
    if "video" in agents and _video_dir(args.models) is None:
        print(f"ecl evaluate-reasoning: skipping video: no video model in "
              f"{Path(args.models or '<no --models>') / 'video'} (train one with `ecl train "
              f"video --out MODELS`)", file=sys.stderr)
        agents.remove("video")
    if "ecl" in agents and args.models is None:
        raise ValueError("agent 'ecl' needs --models DIR (trained perception)")
    return agents


def _sweep(agent, args, questions, frames, out, mid) -> list[dict]:
    """Every question's record for ``agent`` (computed where missing; ``mid``: its
    :func:`models_id`)."""
    records: list[dict | None] = []
    for k, q in enumerate(questions):
        records.append(_read_record(_record_path(out, agent, args.split, k),
                                    _identity(q, args, mid)))
    todo = [k for k, r in enumerate(records) if r is None]
    if not todo:
        return records
    prior = answer_prior() if agent == "random" else None
    model = None
    if agent in MAP_AGENTS:
        model = _map_answerer(agent, args.models)
    elif agent == "video":
        from ecl_baselines.video.predict import VideoAnswerer
        model = VideoAnswerer.load(_video_dir(args.models))
    scenes = list(dict.fromkeys(questions[k].scene_id for k in todo))
    for n, scene in enumerate(scenes):
        ks = [k for k in todo if questions[k].scene_id == scene]
        qs = [questions[k] for k in ks]
        _say(args, f"{agent} {args.split}: scene {n + 1}/{len(scenes)} {scene} "
                   f"({len(qs)} questions)")
        if agent in MAP_AGENTS:
            answers = _answer_scene_map(model, frames[scene], qs)
        elif agent == "video":
            from ecl_sim import exploration as ex
            answers = [{"prediction": a}
                       for a in model.answer(ex.load(frames[scene]), qs)]
        else:
            answers = [{"prediction": random_answer(q, prior)} for q in qs]
        for k, q, a in zip(ks, qs, answers):
            rec = {**_identity(q, args, mid), "kind": q.kind, "cls": q.cls, "answer": q.answer,
                   "scene_id": q.scene_id, **a}
            _write_record(_record_path(out, agent, args.split, k), rec)
            records[k] = rec
    return records


def _thresholds(agent, records, args, out: Path):
    from ecl_agent.reasoning import Thresholds, calibrate
    path = out / CALIBRATION_FILE
    stored = json.loads(path.read_text()) if path.is_file() else {}
    if args.calibrate:
        chosen, grid = calibrate(records, source=f"{args.split} ({len(records)} questions)")
        stored[agent] = {"thresholds": chosen.to_dict(), "grid": grid}
        from ecl_sim.files import write_text_atomic
        write_text_atomic(path, json.dumps(stored, indent=1, sort_keys=True) + "\n")
        _say(args, f"{agent}: thresholds chosen on {args.split}: exist {chosen.exist}, "
                   f"count {chosen.count} (merge {chosen.merge} m); grid in {path}")
        return chosen
    if agent in stored:
        return Thresholds(**stored[agent]["thresholds"])
    return Thresholds()


def _summary(agent, split, records, thresholds) -> dict:
    from ecl_agent.reasoning import answer
    out = {"agent": agent, "split": split}
    for kind in ("exist", "count"):
        mine = [r for r in records if r["kind"] == kind]
        if thresholds is not None:
            right = [answer(kind, r["evidence"], thresholds) == r["answer"] for r in mine]
        else:
            right = [r["prediction"] == r["answer"] for r in mine]
        out[f"{kind}_acc"] = round(sum(right) / len(right), 4) if right else None
        out[f"n_{kind}"] = len(mine)
    if thresholds is not None:
        out["thresholds"] = thresholds.to_dict()
    return out


def run(args) -> dict:
    import torch

    from ecl_sim import exploration as ex
    from ecl_sim.questions import first_questions
    torch.set_num_threads(max(1, args.threads))
    if args.calibrate and args.split not in CALIBRATION_SPLITS:
        raise ValueError(f"--calibrate chooses thresholds on a valid split "
                         f"({', '.join(CALIBRATION_SPLITS)}), not on {args.split!r}")
    out = Path(args.out)
    agents = _agents(args)
    questions = first_questions(args.split, args.questions)
    scenes = list(dict.fromkeys(q.scene_id for q in questions))
    mids = {agent: models_id(agent, args.models) for agent in agents}
    for agent in agents:  # refuse another run's records before exploring anything
        for k, q in enumerate(questions):
            _read_record(_record_path(out, agent, args.split, k),
                         _identity(q, args, mids[agent]))
    root = Path(args.cache) if args.cache else out / "frames"
    _say(args, f"{len(questions)} questions in {len(scenes)} scenes of {args.split}; "
               f"exploration frames in {root}")
    paths = ex.ensure(root, args.split, scenes, steps=args.steps, size=args.size,
                      progress=lambda k, n, s: _say(args, f"exploring {k + 1}/{n} {s}"))
    frames = dict(zip(scenes, paths))
    results = []
    for agent in agents:
        records = _sweep(agent, args, questions, frames, out, mids[agent])
        th = _thresholds(agent, records, args, out) if agent in MAP_AGENTS else None
        results.append(_summary(agent, args.split, records, th))
    from ecl_sim.files import write_text_atomic
    write_text_atomic(out / f"summary_{args.split}.json",
                      json.dumps(results, indent=1, sort_keys=True) + "\n")
    for r in results:
        if args.json:
            print(json.dumps(r, sort_keys=True))
        else:
            print(f"{r['agent']:11s} {r['split']:13s} exist {_pct(r['exist_acc'])} "
                  f"(n={r['n_exist']})  count {_pct(r['count_acc'])} (n={r['n_count']})")
    return {"runs": results}


def _pct(v) -> str:
    return "   -  " if v is None else f"{100 * v:5.1f}%"
