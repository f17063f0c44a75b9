"""Tests of the fidelity measurements (loat_graph/bench/fidelity.py, navmesh.py, scripts/fidelity.py)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from loat_graph.bench import fidelity as fid
from loat_graph.bench.navmesh import (
    ALLENACT_DIR,
    load_allenact_episodes,
    metric_grid_graph,
    navmesh_comparison,
    scene_path_pairs,
)
from loat_graph.episodes import EpisodeSpec
from loat_graph.paths import REPO_ROOT, shared_dir
from loat_graph.scenes import ObjectInstance, OpenablePose, Pose, Scene, get_scene
from loat_graph.sim.world import load_world


def _box(
    id_: str, type_: str, centre: tuple[float, float, float], size: tuple[float, float, float], **kw
) -> ObjectInstance:
    return ObjectInstance(
        id=id_, type=type_, position=centre, aabb_center=centre, aabb_size=size, **kw
    )


def _scene(
    cells: list[tuple[int, int]],
    objects: list[ObjectInstance],
    poses: tuple[OpenablePose, ...] = (),
) -> Scene:
    return Scene(
        name="Toy",
        room_type="kitchen",
        split="train",
        reachable=np.array(cells),
        objects=tuple(objects),
        openable_poses=poses,
    )


# ---------------------------------------------------------------- hand-built scenes


def test_match_instance_gates_horizontally_and_ranks_in_3d():
    lower = _box("d1", "Drawer", (1.0, 0.2, 1.0), (0.4, 0.2, 0.4))
    upper = _box("d2", "Drawer", (1.0, 0.6, 1.0), (0.4, 0.2, 0.4))
    far = _box("d3", "Drawer", (3.0, 0.6, 1.0), (0.4, 0.2, 0.4))
    s = _scene([(0, 0)], [lower, upper, far])
    i, d_xz, d_3d = fid.match_instance(s, "Drawer", (1.05, 0.55, 1.0))
    assert i == 1 and math.isclose(d_xz, 0.05) and math.isclose(d_3d, math.hypot(0.05, 0.05))
    # A y difference of a pivot does not prevent a match; a horizontal one of > 1 m does.
    assert fid.match_instance(s, "Drawer", (1.0, 2.0, 1.0))[0] == 1
    assert fid.match_instance(s, "Drawer", (2.0, 0.6, 2.5)) is None
    assert fid.match_instance(s, "Fridge", (1.0, 0.6, 1.0)) is None


def test_footprint_conflicts_counts_covered_centres_of_floor_standing_objects():
    cells = [(x, z) for x in range(6) for z in range(6)]
    # Covers centres x in {0.5, 0.75}, z in {0.5, 0.75, 1.0}: 6 cells (edges exclusive).
    sofa = _box("s", "Sofa", (0.625, 0.4, 0.75), (0.5, 0.8, 0.75))
    shelf_on_wall = _box("w", "Shelf", (0.625, 1.5, 0.75), (0.5, 0.2, 0.75))
    apple = _box("a", "Apple", (0.625, 0.05, 0.75), (0.5, 0.1, 0.75), pickupable=True)
    conflicts, checked = fid.footprint_conflicts(_scene(cells, [sofa, shelf_on_wall, apple]))
    assert [(c.object_type, c.cells_covered) for c in conflicts] == [("Sofa", 6)]
    assert checked == {"Sofa": 1}


def test_openable_check_uses_the_pose_heading_and_horizon():
    fridge = _box("f", "Fridge", (0.0, 0.9, 1.0), (0.6, 1.8, 0.4), openable=True)
    poses = (
        OpenablePose("Fridge", (0.0, 0.9, 1.02), (0.0, 0.0), 0, 0),  # faces it
        OpenablePose("Fridge", (0.0, 0.9, 1.02), (0.0, 0.0), 180, 0),  # faces away
        OpenablePose("Fridge", (0.0, 0.9, 1.02), (0.1, 0.0), 0, 30),  # off the grid
        OpenablePose("Oven", (0.0, 0.9, 1.0), (0.0, 0.0), 0, 0),
    )  # no such object
    s = _scene([(0, 0), (0, 1), (5, 5)], [fridge], poses)
    checks = fid.check_openable_poses(s)
    assert [c.visible for c in checks] == [True, False, True, False]
    assert [c.on_grid for c in checks] == [True, True, False, True]
    assert [c.matched for c in checks] == [True, True, True, False]
    summary = fid.openable_summary(checks)
    assert (summary["matched"], summary["unmatched"], summary["visible"]) == (3, 1, 2)
    assert math.isclose(summary["recall"], 2 / 3)
    assert summary["recall_per_failing_type"] == {
        "Fridge": {"poses": 3, "visible": 2, "recall": 2 / 3}
    }
    assert summary["moved"] == 0 and summary["share_on_grid"] == 0.75


def test_l_distribution():
    def ep(i: int, room: str, length: int) -> EpisodeSpec:
        return EpisodeSpec(
            id=str(i),
            scene="S",
            room_type=room,
            target="T",
            seen=True,
            start=Pose(0.0, 0.0, 0, 0),
            shortest_path=length,
        )

    d = fid.l_distribution(
        [ep(0, "kitchen", 2), ep(1, "kitchen", 5), ep(2, "bathroom", 9), ep(3, "bathroom", 2)]
    )
    assert d["histogram"] == {"2": 2, "5": 1, "9": 1}
    assert (d["episodes"], d["min"], d["max"], d["median"]) == (4, 2, 9, 3.5)
    assert d["share_long"] == 0.5
    assert d["share_long_per_room_type"] == {"bathroom": 0.5, "kitchen": 0.5}


def test_metric_grid_graph_diagonal_rule():
    # An L: (0,0) (1,0) (1,1); the diagonal (0,0)->(1,1) has both orthogonal neighbours only
    # if (0,1) is reachable too, so it is absent here.
    g = metric_grid_graph(np.array([(0, 0), (1, 0), (1, 1)]), 0.25).toarray()
    assert g[0, 2] == 0 and g[0, 1] == 0.25 and g[1, 2] == 0.25
    g = metric_grid_graph(np.array([(0, 0), (1, 0), (1, 1), (0, 1)]), 0.25).toarray()
    assert math.isclose(g[0, 2], 0.25 * math.sqrt(2))


def test_scene_path_pairs_on_a_corridor():
    cells = [(x, 0) for x in range(12)]
    tv = _box("t", "Television", (2.75, 1.0, 0.0), (0.5, 0.5, 0.1))  # footprint x in [2.5, 3.0]
    s = _scene(cells, [tv])
    start = {"x": 0.0, "y": 0.9, "z": 0.0}
    episodes = [
        {
            "initial_position": start,
            "object_type": "Television",
            "shortest_path_length": 1.0,
            "target_position": {"x": 2.75, "y": 1.0, "z": 0.0},
            "shortest_path": [start, {"x": 1.0, "y": 0.0, "z": 0.0}],
        },
        {
            "initial_position": {"x": 0.1, "y": 0.9, "z": 0.0},
            "object_type": "Television",
            "shortest_path_length": 1.0,
            "target_position": {"x": 2.75, "y": 1.0, "z": 0.0},
        },
    ]
    pairs, skipped = scene_path_pairs(s, episodes)
    assert skipped["start_off_grid"] == 1 and len(pairs) == 1
    # Nearest cell within 1.5 m of the footprint: x = 1.0 m, 4 cells of 0.25 m from the start.
    assert math.isclose(pairs[0].grid, 1.0) and math.isclose(pairs[0].grid_to_endpoint, 1.0)


# ---------------------------------------------------------------- the committed iTHOR scenes


def test_floorplan1_openable_recall_and_grid():
    checks = fid.check_openable_poses(get_scene("FloorPlan1"))
    s = fid.openable_summary(checks)
    assert (s["poses"], s["matched"], s["visible"], s["moved"]) == (24, 24, 24, 0)
    assert s["recall"] == 1.0 and s["share_on_grid"] == 1.0
    conflicts, checked = fid.footprint_conflicts(get_scene("FloorPlan1"))
    assert conflicts == [] and sum(checked.values()) == 13


def test_floorplan401_has_an_unmatched_cart_and_a_missed_garbage_can():
    s = fid.openable_summary(fid.check_openable_poses(get_scene("FloorPlan401")))
    assert (s["poses"], s["matched"], s["unmatched"], s["visible"]) == (8, 7, 1, 6)
    assert s["failures"] == [{"scene": "FloorPlan401", "object_type": "GarbageCan"}]


def test_floorplan29_has_two_parts_and_never_eligible_categories():
    r = fid.scene_summary(load_world("FloorPlan29"))
    assert (r["cells_component"], r["cells_total"]) == (35, 65)
    assert r["never_eligible"]["Egg"] == "hidden"
    assert r["never_eligible"]["LightSwitch"] == "not visible from the component"
    assert "Egg" in fid.never_eligible_summary([r, fid.scene_summary(load_world("FloorPlan1"))])


# ---------------------------------------------------------------- ../shared (AllenAct episodes)


def _allenact_root() -> Path:
    shared = shared_dir()
    if shared is None or not (shared / ALLENACT_DIR).is_dir():
        pytest.skip("the AllenAct episodes (../shared/data/allenact-ithor-objectnav) are absent")
    return shared / ALLENACT_DIR


def test_navmesh_comparison_on_two_scenes():
    episodes = [
        e
        for e in load_allenact_episodes(_allenact_root(), splits=("train",))
        if e["scene"] in ("FloorPlan1", "FloorPlan201")
    ]
    nav = navmesh_comparison([get_scene("FloorPlan1"), get_scene("FloorPlan201")], episodes)
    g = nav["goal_rule"]
    assert nav["episodes_total"] == len(episodes) > 0
    assert g["episodes"] + sum(nav["skipped"].values()) == len(episodes)
    assert g["pearson"] > 0.9 and 0.9 < g["median_ratio"] < 1.1


@pytest.mark.slow
def test_fidelity_script_writes_report_and_json(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "fidelity_script", REPO_ROOT / "scripts" / "fidelity.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    doc_path, json_path = tmp_path / "fidelity.md", tmp_path / "fidelity.json"
    module.main(
        ["--scenes", "FloorPlan1", "FloorPlan29", "--doc", str(doc_path), "--json", str(json_path)]
    )
    doc = json.loads(json_path.read_text())
    for key in ("visibility_recall_openable", "navmesh_path_corr", "navmesh_median_ratio"):
        assert key in doc
    assert doc["visibility_recall_openable"] == 1.0  # 24/24 and 11/11
    assert doc["split_components"] == ["FloorPlan29"]
    text = doc_path.read_text()
    assert text.startswith("# Fidelity") and "scripts/fidelity.py --scenes FloorPlan1" in text
    if shared_dir() is None:
        assert doc["navmesh_path_corr"] is None

    # --json alone writes the figures and no report: the tracked docs/fidelity.md is untouched.
    tracked = REPO_ROOT / "docs" / "fidelity.md"
    before = tracked.read_bytes() if tracked.exists() else None
    reports = []
    real_write_text = module.atomic_write_text
    module.compute = lambda scenes=None: dict(doc)  # the figures again, without recomputing them
    module.atomic_write_text = lambda path, text: (
        reports.append(path) or real_write_text(path, text)
    )
    json_only = tmp_path / "only.json"
    module.main(["--scenes", "FloorPlan1", "--json", str(json_only)])
    assert reports == [] and json.loads(json_only.read_text())["split_components"] == [
        "FloorPlan29"
    ]
    assert (tracked.read_bytes() if tracked.exists() else None) == before
