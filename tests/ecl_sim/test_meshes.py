"""Tests for ecl_sim.meshes: sizes, styles, meshes, articulation, regions, slices, OBJ export."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

import ecl_sim.meshes as M
from ecl_sim.catalog import CATALOG

ALL = list(CATALOG)
ART = list(M.ARTICULATED)
PLAIN = [c for c in ALL if c not in ART]
RECEPTACLES = [c for c in ALL if CATALOG[c].receptacle]
SLICEABLE = [c for c in ALL if CATALOG[c].sliceable]
TOL = 1e-3  # 1 mm


def _sample(cls: str, seed: int = 0):
    rng = np.random.default_rng(seed)
    return M.sample_size(cls, rng), M.sample_style(cls, rng)


def _assets(cls: str, seed: int = 0):
    size, style = _sample(cls, seed)
    if cls in ART:
        return size, style, M.make_articulated(cls, size, style)
    return size, style, (M.make_mesh(cls, size, style),)


def _union_bounds(cls, size, style, assets):
    """Bounds of all parts in the fixture frame (moving part at joint 0)."""
    pts = [assets[0].vertices]
    if cls in ART:
        pts.append(assets[1].vertices + np.asarray(M.articulation(cls, size, style)["origin"]))
    v = np.concatenate(pts)
    return v.min(axis=0), v.max(axis=0)


def _inside_bbox(lo, hi, size, tol=TOL) -> bool:
    w, d, h = size
    return (lo[0] >= -w / 2 - tol and hi[0] <= w / 2 + tol and lo[1] >= -d / 2 - tol
            and hi[1] <= d / 2 + tol and lo[2] >= -tol and hi[2] <= h + tol)


# ----------------------------------------------------------------------------- sampling

@pytest.mark.parametrize("cls", ALL)
def test_sampling_is_deterministic_and_json(cls):
    a, b = _sample(cls, 7), _sample(cls, 7)
    assert a == b
    size, style = a
    assert len(size) == 3 and all(isinstance(x, float) and 0.003 < x < 3.0 for x in size)
    assert json.loads(json.dumps(style)) == style
    assert isinstance(style["variant"], int) and isinstance(style["seed"], int)
    assert style["colors"]
    for rgb in style["colors"].values():
        assert len(rgb) == 3 and all(isinstance(x, int) and 0 <= x <= 255 for x in rgb)


@pytest.mark.parametrize("cls", ALL)
def test_two_seeds_give_different_instances(cls):
    (s1, st1, a1), (s2, st2, a2) = _assets(cls, 1), _assets(cls, 2)
    assert s1 != s2
    assert st1["colors"] != st2["colors"] or st1["variant"] != st2["variant"]
    assert a1[0].digest != a2[0].digest


def test_size_distributions_are_realistic():
    med = {c: np.median([_sample(c, s)[0] for s in range(20)], axis=0) for c in
           ("Apple", "Mug", "Knife", "Fridge", "CounterTop", "BathtubBasin", "TowelHolder")}
    assert 0.07 <= med["Apple"][0] <= 0.09
    assert med["Mug"][0] > med["Mug"][1]  # handle sticks out along x
    assert med["Knife"][0] > 10 * med["Knife"][2]  # lies flat
    assert 1.6 <= med["Fridge"][2] <= 1.9 and 0.6 < med["Fridge"][0] < 0.9
    assert med["CounterTop"][2] < 0.05
    assert med["BathtubBasin"][0] > 1.3
    assert med["TowelHolder"][0] > 0.4


# ----------------------------------------------------------------------------- meshes

@pytest.mark.parametrize("cls", ALL)
def test_mesh_matches_size_and_budget(cls):
    size, style, assets = _assets(cls, 3)
    lo, hi = _union_bounds(cls, size, style, assets)
    np.testing.assert_allclose(hi - lo, size, atol=TOL)
    assert abs(lo[2]) < 1e-9 and abs(lo[0] + hi[0]) < TOL and abs(lo[1] + hi[1]) < TOL
    tris = sum(a.triangles for a in assets)
    limit = 1500 if CATALOG[cls].kind == "fixture" else 400
    assert 12 <= tris <= limit
    for a in assets:
        assert a.vertices.dtype == np.float64 and a.faces.dtype == np.int64
        assert a.face_colors.dtype == np.uint8 and a.face_colors.shape == (a.triangles, 3)


@pytest.mark.parametrize("cls", ALL)
def test_make_mesh_is_pure(cls):
    size, style, assets = _assets(cls, 4)
    again = M.make_articulated(cls, size, style) if cls in ART else (M.make_mesh(cls, size, style),)
    assert [a.digest for a in assets] == [a.digest for a in again]


@pytest.mark.parametrize("cls", ALL)
def test_parts_are_closed_and_outward(cls):
    """Every primitive is a watertight solid with outward (positive-volume) winding."""
    for a in _assets(cls, 5)[2]:
        mesh = trimesh.Trimesh(a.vertices, a.faces, process=False)
        for comp in mesh.split(only_watertight=False):
            assert comp.is_watertight, f"{cls}: open component"
            assert comp.volume > 0, f"{cls}: inverted component"


@pytest.mark.parametrize("cls", PLAIN)
def test_builders_are_close_to_size_before_fitting(cls):
    """make_mesh rescales to the exact size; builders must not rely on large stretches,
    and receptacles must be built exactly (their regions come from the same numbers)."""
    size, style = _sample(cls, 6)
    v, _, _ = M._raw(cls, size, style).arrays()
    scale = np.asarray(size) / (v.max(axis=0) - v.min(axis=0))
    tol = 0.02 if CATALOG[cls].receptacle else 0.2
    assert np.all(np.abs(scale - 1) < tol), scale


@pytest.mark.parametrize("cls", ALL)
def test_collision_boxes_lie_in_the_bbox(cls):
    size, style, assets = _assets(cls, 8)
    origin = np.asarray(M.articulation(cls, size, style)["origin"]) if cls in ART else np.zeros(3)
    for k, a in enumerate(assets):
        if a.collision_boxes is None:
            continue
        off = origin if k == 1 else np.zeros(3)
        for c, hx in a.collision_boxes:
            assert min(hx) > 0
            c = np.asarray(c) + off
            assert _inside_bbox(c - hx, c + hx, size, tol=2e-3), (cls, c, hx)
        lo = np.min([np.asarray(c) - hx for c, hx in a.collision_boxes], axis=0)
        hi = np.max([np.asarray(c) + hx for c, hx in a.collision_boxes], axis=0)
        assert np.all(hi - lo >= 0.75 * a.extents), (cls, hi - lo, a.extents)


CONCAVE = ("Bowl", "Pot", "Pan", "Mug", "Cup", "Plate", "SinkBasin", "BathtubBasin", "GarbageCan", "Shelf",
           "DiningTable", "Toilet", "CoffeeMachine", "Faucet", "FloorLamp", "TowelHolder")


@pytest.mark.parametrize("cls", CONCAVE)
def test_concave_classes_use_collision_boxes(cls):
    a = _assets(cls, 9)[2][0]
    assert a.collision_boxes and len(a.collision_boxes) >= 3


@pytest.mark.parametrize("cls", ART)
def test_make_mesh_rejects_articulated(cls):
    size, style = _sample(cls)
    with pytest.raises(ValueError, match=cls):
        M.make_mesh(cls, size, style)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="Unicorn"):
        M.make_mesh("Unicorn", [0.1, 0.1, 0.1], {})
    with pytest.raises(ValueError, match="Apple"):
        M.make_mesh("Apple", [0.1, -0.1, 0.1], {})
    with pytest.raises(ValueError, match="Apple"):
        M.make_mesh("Apple", [0.1, 0.1], {})
    with pytest.raises(ValueError, match="Apple"):
        M.make_mesh("Apple", [0.08, 0.08, 0.08], {"colors": {"skin": [300, 0, 0]}})
    with pytest.raises(ValueError, match="Mug"):
        M.make_articulated("Mug", [0.12, 0.08, 0.1], {})
    with pytest.raises(ValueError, match="Fridge"):
        M.make_articulated("Fridge", [0.7, 0.7, 1.8], {"hinge": "up"})


def test_style_colours_reach_the_faces():
    size = [0.1, 0.065, 0.03]
    a = M.make_mesh("DishSponge", size, {"colors": {"sponge": [1, 2, 3], "scour": [4, 5, 6]}, "variant": 0})
    assert {tuple(c) for c in a.face_colors} == {(1, 2, 3), (4, 5, 6)}
    top = a.face_colors[np.argmax(a.vertices[a.faces].mean(axis=1)[:, 2])]
    assert tuple(top) == (4, 5, 6)  # the scouring pad is on top
    default = M.make_mesh("DishSponge", size, {})  # missing colours fall back to the palette
    assert default.triangles == a.triangles


@pytest.mark.parametrize("cls", ALL)
def test_empty_style_uses_palette_defaults(cls):
    size, _ = _sample(cls)
    assets = M.make_articulated(cls, size, {}) if cls in ART else (M.make_mesh(cls, size, {}),)
    assert all(a.triangles > 0 for a in assets)


ODD_SIZES = [("Cabinet", [0.3, 0.33, 0.7]), ("Cabinet", [1.2, 0.6, 0.35]), ("Drawer", [0.3, 0.45, 0.1]),
             ("Fridge", [0.6, 0.6, 1.2]), ("Microwave", [0.4, 0.3, 0.22]), ("CounterTop", [3.0, 0.6, 0.04]),
             ("Mug", [0.08, 0.09, 0.1]), ("Pan", [0.2, 0.25, 0.05]), ("Shelf", [0.5, 0.25, 0.5]),
             ("SinkBasin", [0.8, 0.5, 0.25]), ("DiningTable", [2.0, 0.8, 0.75])]


@pytest.mark.parametrize("cls,size", ODD_SIZES)
def test_unusual_sizes_still_fit(cls, size):
    for variant in range(3):
        style = {"variant": variant, "hinge": "+x" if variant else "-x"}
        assets = M.make_articulated(cls, size, style) if cls in ART else (M.make_mesh(cls, size, style),)
        lo, hi = _union_bounds(cls, size, style, assets)
        np.testing.assert_allclose(hi - lo, size, atol=TOL)
        for r in M.receptacle_regions(cls, size, style):
            assert r["max_height"] > 0.01 and min(r["half_extents"]) > 0.003


@pytest.mark.parametrize("holder,item", [("TowelHolder", "Towel"), ("HandTowelHolder", "HandTowel"),
                                         ("ToiletPaperHanger", "ToiletPaper")])
def test_hanging_items_clear_the_wall(holder, item):
    """A holder's back is against the wall (-y); what hangs on it must not poke through."""
    for seed in range(10):
        hs, hst = _sample(holder, seed)
        isz = _sample(item, seed + 100)[0]
        (r,) = M.receptacle_regions(holder, hs, hst)
        assert r["hang"]
        assert r["center"][1] - isz[1] / 2 >= -hs[1] / 2 - 0.005, (hs, isz, r)


# ----------------------------------------------------------------------------- look-alikes

def _tip_width(cls, seed):
    """Width (in y, relative to d) of the last 5% of a flat utensil's length."""
    size, _, (a,) = _assets(cls, seed)
    v = a.vertices[a.vertices[:, 0] > size[0] / 2 - 0.05 * size[0]]
    return (v[:, 1].max() - v[:, 1].min()) / size[1], size[0]


@pytest.mark.parametrize("seed", range(4))
def test_look_alikes_differ_in_geometry(seed):
    # Mug vs Cup: the mug's handle makes it wider than deep and adds triangles.
    (ms, _, (mug,)), (cs, _, (cup,)) = _assets("Mug", seed), _assets("Cup", seed)
    assert ms[0] / ms[1] > 1.25 and cs[0] / cs[1] < 1.05
    assert mug.triangles > cup.triangles
    # Pot vs Pan: pan low with one long handle; pot deep with two side handles.
    (ps, _, (pan,)), (os_, _, (pot,)) = _assets("Pan", seed), _assets("Pot", seed)
    assert ps[2] < 0.6 * os_[2] and ps[0] / ps[1] > 1.5 > os_[0] / os_[1]
    pan_x = pan.vertices[:, 0]
    assert (pan_x > 0.25 * ps[0]).sum() < 0.2 * len(pan_x)  # one-sided handle
    pot_x = pot.vertices[:, 0]
    assert pot_x.max() == pytest.approx(-pot_x.min(), abs=TOL)  # symmetric handles
    # Knife vs ButterKnife: longer, pointed vs shorter, rounded.
    kt, kl = _tip_width("Knife", seed)
    bt, bl = _tip_width("ButterKnife", seed)
    assert kl > bl and kt < 0.5 < bt
    # Apple vs Tomato: apple round/tall with a stem; tomato flat with a green calyx.
    (asz, ast, (apple,)), (tsz, tst, (tom,)) = _assets("Apple", seed), _assets("Tomato", seed)
    assert asz[2] / asz[0] > 0.9 > 0.8 > tsz[2] / tsz[0]
    stem = tuple(ast["colors"]["stem"])
    a_top = apple.vertices[apple.faces].mean(axis=1)[:, 2] > 0.85 * asz[2]
    assert any(tuple(c) == stem for c in apple.face_colors[a_top])
    calyx = tuple(tst["colors"]["calyx"])
    top = tom.vertices[tom.faces].mean(axis=1)[:, 2] > 0.85 * tsz[2]
    assert any(tuple(c) == calyx for c in tom.face_colors[top])
    assert not any(tuple(c) == calyx for c in tom.face_colors[~top])


def test_shakers_differ_in_colour():
    salt = [np.mean(_sample("SaltShaker", s)[1]["colors"]["body"]) for s in range(10)]
    pepper = [np.mean(_sample("PepperShaker", s)[1]["colors"]["body"]) for s in range(10)]
    assert min(salt) > 150 > 110 > max(pepper)


def test_towel_is_larger_than_hand_towel():
    t = np.median([np.prod(_sample("Towel", s)[0][:2]) for s in range(10)])
    ht = np.median([np.prod(_sample("HandTowel", s)[0][:2]) for s in range(10)])
    cl = np.median([np.prod(_sample("Cloth", s)[0][:2]) for s in range(10)])
    assert t > 2 * ht > 2 * cl


# ----------------------------------------------------------------------------- articulation

@pytest.mark.parametrize("cls", ALL)
def test_articulation_only_for_articulated(cls):
    size, style = _sample(cls)
    j = M.articulation(cls, size, style)
    if cls not in ART:
        assert j is None
        return
    assert json.loads(json.dumps(j)) == j
    assert set(j) == {"type", "axis", "origin", "lower", "upper"} and j["lower"] == 0.0
    if cls == "Drawer":
        assert j["type"] == "prismatic" and j["axis"] == [0.0, 1.0, 0.0]
        assert j["upper"] == pytest.approx(0.7 * size[1], rel=0.01)
    else:
        assert j["type"] == "revolute" and abs(j["axis"][2]) == 1.0 and 1.6 <= j["upper"] <= 1.9
        assert abs(abs(j["origin"][0]) - size[0] / 2) < TOL  # hinge at a side edge
    assert 0 < j["origin"][1] < size[1] / 2  # at the front


def _rotz(v, ang):
    c, s = math.cos(ang), math.sin(ang)
    return v @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T


@pytest.mark.parametrize("cls", ART)
@pytest.mark.parametrize("seed", range(3))
def test_moving_part_fits_closed_and_clears_open(cls, seed):
    size, style, (carcass, moving) = _assets(cls, seed)
    j = M.articulation(cls, size, style)
    o = np.asarray(j["origin"])
    closed = moving.vertices + o
    assert _inside_bbox(closed.min(axis=0), closed.max(axis=0), size)
    assert moving.collision_boxes and carcass.collision_boxes
    assert len(carcass.collision_boxes) >= 5  # panels of a hollow carcass
    w, d, h = size
    if j["type"] == "revolute":
        ang = j["upper"] * j["axis"][2]
        opened = _rotz(moving.vertices, ang) + o
        # fully open: no vertex of the door is inside the carcass footprint
        inner = ((np.abs(opened[:, 0]) < w / 2 - TOL) & (opened[:, 1] < o[1] - TOL))
        assert not inner.any()
        mid = _rotz(moving.vertices, 0.5 * ang) + o
        assert mid[:, 1].max() > d / 2 + 0.1  # it swings outward (+y)
    else:
        opened = moving.vertices + o + np.array([0, j["upper"], 0])
        assert opened[:, 1].min() < o[1] - 0.02  # the tray still has its back inside
        assert opened[:, 1].max() > d / 2 + 0.3  # and is well out


def test_hinge_side_follows_style():
    size = [0.6, 0.55, 0.8]
    a = M.articulation("Cabinet", size, {"hinge": "-x"})
    b = M.articulation("Cabinet", size, {"hinge": "+x"})
    assert a["origin"][0] < 0 < b["origin"][0] and a["axis"][2] == -b["axis"][2]


# ----------------------------------------------------------------------------- regions

@pytest.mark.parametrize("cls", ALL)
def test_receptacle_regions(cls):
    size, style = _sample(cls, 11)
    regions = M.receptacle_regions(cls, size, style)
    assert json.loads(json.dumps(regions)) == regions
    if not CATALOG[cls].receptacle:
        assert regions == []
        return
    assert regions
    origin = np.asarray(M.articulation(cls, size, style)["origin"]) if cls == "Drawer" else np.zeros(3)
    for r in regions:
        assert set(r) == {"center", "half_extents", "max_height", "inside", "link", "hang"}
        assert r["link"] == ("moving" if cls == "Drawer" else "base")
        assert r["hang"] == (cls in ("TowelHolder", "HandTowelHolder", "ToiletPaperHanger"))
        c = np.asarray(r["center"]) + (origin if r["link"] == "moving" else 0)
        hx, hy = r["half_extents"]
        assert hx > 0 and hy > 0 and r["max_height"] > 0
        lo, hi = c - (hx, hy, 0), c + (hx, hy, 0)
        assert _inside_bbox(lo, hi, size), (cls, r)
        if r["inside"] and r["max_height"] < 0.5:  # enclosed: the ceiling is inside too
            assert c[2] + r["max_height"] <= size[2] + TOL


ENCLOSED = ("Fridge", "Cabinet", "Drawer", "Microwave", "GarbageCan", "SinkBasin", "BathtubBasin", "Bowl",
            "Pot", "Pan", "Mug", "Cup")


@pytest.mark.parametrize("cls", ENCLOSED)
def test_enclosed_regions_sit_on_a_floor_inside(cls):
    size, style = _sample(cls, 12)
    regions = M.receptacle_regions(cls, size, style)
    assert all(r["inside"] for r in regions)
    assert min(r["center"][2] for r in regions) < 0.25 * size[2]


def test_fridge_has_a_region_per_shelf_plus_floor():
    for seed in range(4):
        size, style = _sample("Fridge", seed)
        regions = M.receptacle_regions("Fridge", size, style)
        assert len(regions) == 3 + style["variant"]
        zs = [r["center"][2] for r in regions]
        assert zs == sorted(zs) and len(set(np.round(zs, 3))) == len(zs)
        for a, b in zip(regions, regions[1:]):  # each region's ceiling is the next shelf
            assert a["center"][2] + a["max_height"] <= b["center"][2] + TOL


def test_shelf_regions_per_board():
    size, style = [0.8, 0.35, 1.5], {"variant": 1}
    regions = M.receptacle_regions("Shelf", size, style)
    assert len(regions) == 4 and regions[-1]["center"][2] == pytest.approx(1.5)


# ----------------------------------------------------------------------------- slices

@pytest.mark.parametrize("cls", ALL)
def test_slice_layout(cls):
    size, style = _sample(cls, 13)
    pieces = M.slice_layout(cls, size)
    if not CATALOG[cls].sliceable:
        assert pieces == []
        return
    assert 3 <= len(pieces) <= 7
    w, d, h = size
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for pc in pieces:
        assert pc["cls"] == CATALOG[cls].slices_into
        sz, off = np.asarray(pc["size"]), np.asarray(pc["offset"])
        ext = sz[[1, 0, 2]] if round(pc["yaw"]) % 180 == 90 else sz
        lo = np.minimum(lo, off - ext * (0.5, 0.5, 0))
        hi = np.maximum(hi, off + ext * (0.5, 0.5, 1))
        mesh = M.make_mesh(pc["cls"], pc["size"], style)  # the parent's style works for slices
        np.testing.assert_allclose(mesh.extents, pc["size"], atol=TOL)
        cut = tuple(style["colors"]["cut"])
        assert any(tuple(c) == cut for c in mesh.face_colors)
    assert _inside_bbox(lo, hi, size, tol=2e-3)
    np.testing.assert_allclose((hi - lo)[:2], size[:2], rtol=0.05)
    assert (hi - lo)[2] > 0.75 * h


def test_bread_makes_more_slices_than_apple():
    assert len(M.slice_layout("Bread", [0.28, 0.12, 0.1])) >= 5
    assert 3 <= len(M.slice_layout("Apple", [0.08, 0.08, 0.08])) <= 4


# ----------------------------------------------------------------------------- OBJ export

def test_write_obj_is_content_addressed(tmp_path):
    size, style = _sample("Mug", 1)
    a = M.make_mesh("Mug", size, style)
    p1 = M.write_obj(a, tmp_path)
    p2 = M.write_obj(M.make_mesh("Mug", size, style), tmp_path)
    p3 = M.write_obj(M.make_mesh("Mug", size, _sample("Mug", 2)[1]), tmp_path)
    assert p1 == p2 != p3 and p1.suffix == ".obj" and p1.stem == a.digest
    sha = p1.stem
    assert (tmp_path / f"{sha}.mtl").exists() and (tmp_path / f"{sha}.png").exists()
    mtl = (tmp_path / f"{sha}.mtl").read_text()
    assert "Kd 1 1 1" in mtl and f"map_Kd {sha}.png" in mtl
    text = p1.read_text()
    assert text.count("\nf ") == a.triangles and text.count("\nvn ") == a.triangles
    assert text.count("\nvt ") == len({tuple(c) for c in a.face_colors})
    mtime = p1.stat().st_mtime_ns
    M.write_obj(a, tmp_path)  # existing file: not rewritten
    assert p1.stat().st_mtime_ns == mtime
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("ECL_SIM_CACHE", str(tmp_path / "c"))
    assert M.default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv("ECL_SIM_CACHE")
    assert M.default_cache_dir().parts[-2:] == ("ecl_sim", "meshes")


@pytest.fixture(scope="module")
def bullet():
    pb = pytest.importorskip("pybullet")
    cid = pb.connect(pb.DIRECT)
    yield pb, cid
    pb.disconnect(cid)


def _render_top(pb, cid, path, height):
    vs = pb.createVisualShape(pb.GEOM_MESH, fileName=str(path), physicsClientId=cid)
    assert vs >= 0
    body = pb.createMultiBody(baseVisualShapeIndex=vs, physicsClientId=cid)
    view = pb.computeViewMatrix([0, 0, height + 0.6], [0, 0, 0], [0, 1, 0])
    proj = pb.computeProjectionMatrixFOV(30, 1, 0.01, 5)
    img = pb.getCameraImage(32, 32, view, proj, renderer=pb.ER_TINY_RENDERER, lightAmbientCoeff=1.0,
                            lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0, shadow=0, physicsClientId=cid)[2]
    pb.removeBody(body, physicsClientId=cid)
    return np.reshape(np.asarray(img, np.uint8), (32, 32, 4))[:, :, :3]


def test_obj_renders_palette_colours(bullet, tmp_path):
    pb, cid = bullet
    top, edge = [200, 40, 90], [20, 180, 60]
    a = M.make_mesh("CounterTop", [0.6, 0.6, 0.04], {"colors": {"top": top, "edge": edge}, "variant": 0})
    img = _render_top(pb, cid, M.write_obj(a, tmp_path), 0.04)
    assert np.abs(img[16, 16].astype(int) - top).max() <= 8
    b = M.make_mesh("CounterTop", [0.6, 0.6, 0.04], {"colors": {"top": [30, 60, 220]}, "variant": 0})
    img = _render_top(pb, cid, M.write_obj(b, tmp_path), 0.04)
    assert np.abs(img[16, 16].astype(int) - [30, 60, 220]).max() <= 8


@pytest.mark.parametrize("cls", ["Apple", "Mug", "Fridge", "Toilet", "Fork", "TowelHolder"])
def test_obj_loads_in_pybullet(bullet, tmp_path, cls):
    pb, cid = bullet
    for a in _assets(cls, 0)[2]:
        vs = pb.createVisualShape(pb.GEOM_MESH, fileName=str(M.write_obj(a, tmp_path)), physicsClientId=cid)
        assert vs >= 0
        col = pb.createCollisionShape(pb.GEOM_MESH, vertices=a.vertices.tolist(), physicsClientId=cid)
        assert col >= 0
