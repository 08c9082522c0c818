"""The instruction parser: decoding to programs, bad input, training plumbing, resume."""

import numpy as np
import pytest
import torch

from ecl_agent import parser as P
from ecl_agent import parser_eval as PE
from ecl_agent.parser_data import task_key
from ecl_agent.checkpoint import load, save
from ecl_sim.tasks import TASK_KEYS

CFG = P.ParserConfig()

# (task, knife, hand-written program text). Template rules: ecl_sim/programs.py docstring.
TEMPLATES = [
    (("pick_and_place_simple", "Apple", "CounterTop", None, None, False), "Knife",
     "1. GotoLocation(Apple), 2. PickupObject(Apple), 3. GotoLocation(CounterTop), "
     "4. PutObject(Apple, CounterTop)"),
    (("pick_and_place_simple", "Apple", "DiningTable", None, None, True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Apple), "
     "4. SliceObject(Apple), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(AppleSliced), 8. PickupObject(AppleSliced), "
     "9. GotoLocation(DiningTable), 10. PutObject(AppleSliced, DiningTable)"),
    (("pick_two_obj_and_place", "Mug", "Cabinet", None, None, False), "Knife",
     "1. GotoLocation(Mug), 2. PickupObject(Mug), 3. GotoLocation(Cabinet), "
     "4. OpenObject(Cabinet), 5. PutObject(Mug, Cabinet), 6. CloseObject(Cabinet), "
     "7. GotoLocation(Mug), 8. PickupObject(Mug), 9. GotoLocation(Cabinet), "
     "10. OpenObject(Cabinet), 11. PutObject(Mug, Cabinet), 12. CloseObject(Cabinet)"),
    (("pick_two_obj_and_place", "Bread", "Fridge", None, None, True), "ButterKnife",
     "1. GotoLocation(ButterKnife), 2. PickupObject(ButterKnife), 3. GotoLocation(Bread), "
     "4. SliceObject(Bread), 5. GotoLocation(CounterTop), "
     "6. PutObject(ButterKnife, CounterTop), 7. GotoLocation(BreadSliced), "
     "8. PickupObject(BreadSliced), 9. GotoLocation(Fridge), 10. OpenObject(Fridge), "
     "11. PutObject(BreadSliced, Fridge), 12. CloseObject(Fridge), "
     "13. GotoLocation(BreadSliced), 14. PickupObject(BreadSliced), 15. GotoLocation(Fridge), "
     "16. OpenObject(Fridge), 17. PutObject(BreadSliced, Fridge), 18. CloseObject(Fridge)"),
    (("look_at_obj_in_light", "Candle", None, None, "DeskLamp", False), "Knife",
     "1. GotoLocation(Candle), 2. PickupObject(Candle), 3. GotoLocation(DeskLamp), "
     "4. ToggleObject(DeskLamp)"),
    (("look_at_obj_in_light", "Tomato", None, None, "FloorLamp", True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Tomato), "
     "4. SliceObject(Tomato), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(TomatoSliced), 8. PickupObject(TomatoSliced), "
     "9. GotoLocation(FloorLamp), 10. ToggleObject(FloorLamp)"),
    (("pick_clean_then_place_in_recep", "Plate", "DiningTable", None, None, False), "Knife",
     "1. GotoLocation(Plate), 2. PickupObject(Plate), 3. GotoLocation(SinkBasin), "
     "4. CleanObject(Plate), 5. GotoLocation(DiningTable), 6. PutObject(Plate, DiningTable)"),
    (("pick_clean_then_place_in_recep", "Apple", "CounterTop", None, None, True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Apple), "
     "4. SliceObject(Apple), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(AppleSliced), 8. PickupObject(AppleSliced), 9. GotoLocation(SinkBasin), "
     "10. CleanObject(AppleSliced), 11. GotoLocation(CounterTop), "
     "12. PutObject(AppleSliced, CounterTop)"),
    (("pick_heat_then_place_in_recep", "Potato", "CounterTop", None, None, False), "Knife",
     "1. GotoLocation(Potato), 2. PickupObject(Potato), 3. GotoLocation(Microwave), "
     "4. HeatObject(Potato), 5. GotoLocation(CounterTop), 6. PutObject(Potato, CounterTop)"),
    (("pick_heat_then_place_in_recep", "Bread", "DiningTable", None, None, True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Bread), "
     "4. SliceObject(Bread), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(BreadSliced), 8. PickupObject(BreadSliced), 9. GotoLocation(Microwave), "
     "10. HeatObject(BreadSliced), 11. GotoLocation(DiningTable), "
     "12. PutObject(BreadSliced, DiningTable)"),
    (("pick_cool_then_place_in_recep", "WineBottle", "Cabinet", None, None, False), "Knife",
     "1. GotoLocation(WineBottle), 2. PickupObject(WineBottle), 3. GotoLocation(Fridge), "
     "4. CoolObject(WineBottle), 5. GotoLocation(Cabinet), 6. OpenObject(Cabinet), "
     "7. PutObject(WineBottle, Cabinet), 8. CloseObject(Cabinet)"),
    (("pick_cool_then_place_in_recep", "Lettuce", "DiningTable", None, None, True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Lettuce), "
     "4. SliceObject(Lettuce), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(LettuceSliced), 8. PickupObject(LettuceSliced), "
     "9. GotoLocation(Fridge), 10. CoolObject(LettuceSliced), 11. GotoLocation(DiningTable), "
     "12. PutObject(LettuceSliced, DiningTable)"),
    (("pick_and_place_with_movable_recep", "Fork", "DiningTable", "Mug", None, False), "Knife",
     "1. GotoLocation(Fork), 2. PickupObject(Fork), 3. GotoLocation(Mug), "
     "4. PutObject(Fork, Mug), 5. PickupObject(Mug), 6. GotoLocation(DiningTable), "
     "7. PutObject(Mug, DiningTable)"),
    (("pick_and_place_with_movable_recep", "Potato", "Fridge", "Pan", None, True), "Knife",
     "1. GotoLocation(Knife), 2. PickupObject(Knife), 3. GotoLocation(Potato), "
     "4. SliceObject(Potato), 5. GotoLocation(CounterTop), 6. PutObject(Knife, CounterTop), "
     "7. GotoLocation(PotatoSliced), 8. PickupObject(PotatoSliced), 9. GotoLocation(Pan), "
     "10. PutObject(PotatoSliced, Pan), 11. PickupObject(Pan), 12. GotoLocation(Fridge), "
     "13. OpenObject(Fridge), 14. PutObject(Pan, Fridge), 15. CloseObject(Fridge)"),
]


def _task(t):
    return dict(zip(TASK_KEYS, t))


def _probs(task, peak=0.9, in_domain=0.95):
    """Per-head probabilities putting ``peak`` on ``task``'s values (rest spread evenly)."""
    target = {k: int(v[0]) for k, v in P.encode_targets([task], CFG).items()}
    out = {}
    for head, k in CFG.head_sizes().items():
        p = np.full(k, (1 - peak) / (k - 1))
        p[target[head]] = peak
        out[head] = p
    out["in_domain"] = np.array([1 - in_domain, in_domain])
    return out


@pytest.mark.parametrize("values,knife,expected", TEMPLATES,
                         ids=[f"{t[0]}-{'sliced' if t[5] else 'whole'}" for t, _, _ in TEMPLATES])
def test_parse_output_gives_the_template_program(values, knife, expected):
    task, conf = P.decode(_probs(_task(values)), CFG)
    assert task == _task(values)
    assert conf == pytest.approx(0.9 * 0.95)
    result = P._result(task, conf, knife)
    assert result["program_text"] == expected
    assert len(result["program"]) == expected.count(". ")
    assert set(result) == {*TASK_KEYS, "families", "program", "program_text", "alternatives",
                           "confidence"}
    assert result["families"] == {} and result["alternatives"] == {}


def test_inconsistent_argmax_is_repaired_with_low_confidence():
    task = _task(("pick_and_place_with_movable_recep", "Fork", "DiningTable", "Mug", None, False))
    probs = _probs(task)
    probs["mrecep_target"][:] = 0.0
    probs["mrecep_target"][0] = 0.6                                   # null wins...
    probs["mrecep_target"][CFG.classes.index("Mug")] = 0.4            # ...Mug second
    decoded, conf = P.decode(probs, CFG)
    assert decoded == task
    assert conf == pytest.approx(0.4 * 0.95)


def test_no_valid_combination_gives_empty_program_and_zero_confidence():
    probs = _probs(_task(("pick_and_place_simple", "Apple", "CounterTop", None, None, False)))
    for head in P.ARG_FIELDS:  # every candidate object is a fixture: nothing can be valid
        probs[head][:] = 0.0
        probs[head][CFG.classes.index("Toaster")] = 1.0
    task, conf = P.decode(probs, CFG)
    assert conf == 0.0
    result = P._result(task, conf, "Knife")
    assert result["program"] == [] and result["program_text"] == "" and result["confidence"] == 0


def test_out_of_domain_probability_lowers_confidence():
    task = _task(("pick_and_place_simple", "Apple", "CounterTop", None, None, False))
    _, high = P.decode(_probs(task, in_domain=0.99), CFG)
    _, low = P.decode(_probs(task, in_domain=0.02), CFG)
    assert low < 0.05
    assert high > 0.8


def test_ambiguous_classes_count_only_for_the_lenient_match():
    gold = _task(("look_at_obj_in_light", "Candle", None, None, "DeskLamp", False))
    assert PE._same_up_to_ambiguity({**gold, "toggle_target": "FloorLamp"}, gold)
    assert not PE._same_up_to_ambiguity({**gold, "object_target": "Vase"}, gold)


LAMP_TASK = ("look_at_obj_in_light", "Candle", None, None, "FloorLamp", False)


def _parse_of(values, text, second=None):
    """The parse of ``text`` from probabilities peaked on ``values`` (``second``: a class
    given the toggle head's second-highest probability)."""
    task = _task(values)
    probs = _probs(task)
    if second is not None:
        probs["toggle_target"][CFG.classes.index(second)] = 0.05
    decoded, conf = P.decode(probs, CFG)
    return P._result(decoded, conf, "Knife", P.read_families(text, decoded, probs, CFG))


def test_a_lamp_the_text_does_not_name_is_parsed_as_the_lamp_family():
    r = _parse_of(LAMP_TASK, "look at the candle under the lamp", second="DeskLamp")
    assert r["toggle_target"] == "FloorLamp"  # the parser's class stays, for the program
    assert r["families"] == {"toggle_target": "DeskLamp|FloorLamp"}
    assert r["alternatives"] == {"FloorLamp": ["DeskLamp"]}
    assert "GotoLocation(FloorLamp)" in r["program_text"]
    named = _parse_of(LAMP_TASK, "look at the candle under the floor lamp")
    assert named["families"] == {} and named["alternatives"] == {}
    fork = _parse_of(("pick_and_place_simple", "Fork", "Drawer", None, None, False),
                     "put the fork in the drawer")
    assert fork["families"] == {}


def test_the_family_rule_accepts_a_family_only_where_the_sentence_does_not_name_the_class():
    gold = _task(("look_at_obj_in_light", "Candle", None, None, "DeskLamp", False))
    text = "look at the candle under the lamp"
    family = _parse_of(LAMP_TASK, text)
    assert task_key(family) != task_key(gold)            # strict: wrong
    assert PE.right_by_family(family, gold, text)             # the family holds DeskLamp
    named = "look at the candle under the desk lamp"         # the text names the class
    assert not PE.right_by_family(family, gold, named)
    unseen = "look at the candle under the reading lamp"    # unseen-only, still a name
    assert not PE.right_by_family(family, gold, unseen)
    plain = {**family, "families": {}}                       # a wrong class, no family
    assert not PE.right_by_family(plain, gold, text)
    assert PE.right_by_family({**family, "toggle_target": "DeskLamp"}, gold, named)
    vase = {**family, "object_target": "Vase"}               # other fields stay strict
    assert not PE.right_by_family(vase, gold, text)


# --- a tiny trained model: plumbing, bad input, resume ------------------------------------

TINY = [
    ("put the apple on the counter", ("pick_and_place_simple", "Apple", "CounterTop", None,
                                      None, False)),
    ("wash a plate and put it on the table", ("pick_clean_then_place_in_recep", "Plate",
                                              "DiningTable", None, None, False)),
    ("look at the candle under the lamp", ("look_at_obj_in_light", "Candle", None, None,
                                           "DeskLamp", False)),
    ("put a fork in a mug on the table", ("pick_and_place_with_movable_recep", "Fork",
                                          "DiningTable", "Mug", None, False)),
]
TINY_EXAMPLES = [{"text": t, "task": _task(v)} for t, v in TINY]
TINY_ARGS = {"examples": TINY_EXAMPLES, "batch_size": 4, "train_layers": 1, "progress": False}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("parser")
    summary = P.train_parser(out, steps=2, **TINY_ARGS)
    return out, summary, P.ParserModel.load(out)


def test_training_writes_a_resumable_checkpoint(tiny):
    out, summary, _ = tiny
    assert summary["steps"] == 2 and summary["resumed_from"] == 0 and summary["loss"] > 0
    payload = load(out / "parser.pt")
    assert payload["step"] == 2 and payload["config"]["parser"]["train_layers"] == 1
    assert any(k.startswith("encoder.encoder.layer.5.") for k in payload["model"])
    assert not any(k.startswith("encoder.embeddings.") for k in payload["model"])


def test_the_checkpoint_keeps_the_training_vocabulary_and_splits_unknown_compounds(tiny):
    out, _, model = tiny
    assert load(out / "parser.pt")["vocabulary"] == sorted(
        {w for t, _ in TINY for w in t.split()})
    assert "plate" in model.vocabulary and "tablecandle" not in model.vocabulary
    # "tablecandle" is read as "table candle": the same parse, probabilities and all
    split, joined = model.parse_batch(["look at the table candle", "look at the tablecandle"])
    assert split == joined


def test_a_checkpoint_without_vocabulary_loads_with_a_warning(tmp_path, tiny):
    out, _, _ = tiny
    payload = load(out / "parser.pt")
    del payload["vocabulary"]
    save(tmp_path / "parser.pt", payload)
    with pytest.warns(UserWarning, match="no training vocabulary"):
        model = P.ParserModel.load(tmp_path)
    assert model.vocabulary == frozenset()
    assert model.parse("look at the tablecandle")["task_type"]


def test_parse_and_parse_batch_agree(tiny):
    model = tiny[2]
    texts = ["put the apple on the counter", "look at the candle under the lamp please"]
    batch = model.parse_batch(texts)
    for text, r in zip(texts, batch):
        single = model.parse(text)
        assert single["task_type"] == r["task_type"]
        assert single["confidence"] == pytest.approx(r["confidence"], abs=1e-4)
        assert 0.0 <= r["confidence"] <= 1.0
        assert set(r) == {*TASK_KEYS, "families", "program", "program_text", "alternatives",
                          "confidence"}


@pytest.mark.parametrize("bad", ["", "   \n"])
def test_empty_instruction_is_a_clear_error(tiny, bad):
    with pytest.raises(ValueError, match="empty"):
        tiny[2].parse(bad)
    with pytest.raises(ValueError, match=r"texts\[1\]"):
        tiny[2].parse_batch(["put the apple on the counter", bad])


def test_non_string_input_is_a_clear_error(tiny):
    with pytest.raises(ValueError, match="string"):
        tiny[2].parse(None)
    with pytest.raises(ValueError, match="list"):
        tiny[2].parse_batch("put the apple on the counter")


@pytest.mark.parametrize("text", ["apple " * 2000, "Stell den Becher bitte auf den Tisch",
                                  "把杯子放在桌子上", "put the laptop on the sofa", "?!#"])
def test_odd_input_gives_a_result_not_a_crash(tiny, text):
    r = tiny[2].parse(text)
    assert 0.0 <= r["confidence"] <= 1.0
    assert r["confidence"] == 0.0 or r["program"]


def test_resumed_training_equals_uninterrupted(tmp_path, tiny):
    out, _, _ = tiny
    straight = tmp_path / "straight"
    P.train_parser(straight, steps=3, **TINY_ARGS)
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    (resumed / "parser.pt").write_bytes((out / "parser.pt").read_bytes())
    summary = P.train_parser(resumed, steps=3, **TINY_ARGS)
    assert summary["resumed_from"] == 2
    a, b = load(straight / "parser.pt")["model"], load(resumed / "parser.pt")["model"]
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_resume_with_other_settings_is_refused(tiny):
    with pytest.raises(ValueError, match="train_layers"):
        P.train_parser(tiny[0], steps=3, **{**TINY_ARGS, "train_layers": 2})


def test_evaluate_reports_exact_match_and_failures(tiny):
    result = PE.evaluate(tiny[2], TINY_EXAMPLES)
    assert result["n"] == 4 and 0.0 <= result["exact_match"] <= result["exact_match_lenient"]
    assert result["exact_match"] <= result["exact_match_family"] <= result["exact_match_lenient"]
    assert result["n_failures"] == round(4 * (1 - result["exact_match"]))
    assert set(result["per_field"]) == set(TASK_KEYS)


def test_term_breakdown_counts_texts_with_each_term_and_without_any():
    texts = ["Put the saucepan on the stove", "two saucepans in the sink",
             "Refrigerate the apple", "put the apple in the fridge", "pan on the stove"]
    hits = [True, False, False, True, True]
    out = PE.term_breakdown(texts, hits, ("saucepan", "refrigerate", "washbasin"))
    assert out["per_term"] == {
        "saucepan": {"n": 2, "exact_match": 0.5, "exact_match_family": 0.5},
        "refrigerate": {"n": 1, "exact_match": 0.0, "exact_match_family": 0.0}}
    assert out["n_without_terms"] == 2 and out["exact_match_without_terms"] == 1.0
    assert out["n_with_terms"] == 3 and out["exact_match_with_terms"] == pytest.approx(1 / 3)
    family = PE.term_breakdown(texts, hits, ("saucepan",), [True, True, False, True, True])
    assert family["per_term"]["saucepan"] == {"n": 2, "exact_match": 0.5,
                                              "exact_match_family": 1.0}
    assert family["exact_match_without_terms_family"] == pytest.approx(2 / 3)


def test_whole_word_masking_masks_every_piece_of_a_chosen_word():
    from ecl_agent.language_model import load_encoder
    tok = load_encoder(CFG.model_name).tokenizer
    batch = tok(["put the refrigerated mug in the washbasin"] * 8, return_tensors="pt",
                padding=True)
    torch.manual_seed(0)
    ids = P._mask_words(batch, tok, 0.5)
    assert (ids == tok.mask_token_id).any()
    for row in range(ids.shape[0]):
        words = batch.word_ids(row)
        for w in {w for w in words if w is not None}:
            cols = [c for c, x in enumerate(words) if x == w]
            masked = {bool(ids[row, c] == tok.mask_token_id) for c in cols}
            assert len(masked) == 1  # all pieces of a word, or none
        specials = [c for c, x in enumerate(words) if x is None]
        assert all(ids[row, c] == batch["input_ids"][row, c] for c in specials)
