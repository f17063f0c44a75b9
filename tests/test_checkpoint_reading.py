"""Reading checkpoints and PyG graph files: a bad file gets one line naming it and what is wrong,
never torch's advice to load with ``weights_only=False``, and never runs code the file names."""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest
import torch

from loat_graph.a3c.method import load_agent
from loat_graph.paths import data_dir
from loat_graph.policy.checkpoint import (
    FORMAT,
    VERSION,
    read_checkpoint,
    save_checkpoint,
)


def _scene_and_world(world):
    return world.scene, world


def _one_line_without_advice(msg: str, path: Path) -> None:
    assert "\n" not in msg and str(path) in msg
    assert "weights_only" not in msg and "trusted source" not in msg


def _save(path: Path, model: torch.nn.Module, **extra) -> Path:
    return save_checkpoint(
        path, model, {"hidden": 4}, {"method": "loat"}, {"decisions": 0}, extra=extra or None
    )


def test_random_bytes_get_one_line_without_torch_advice(tmp_path):
    path = tmp_path / "random.pt"
    path.write_bytes(random.Random(0).randbytes(4096))
    with pytest.raises(
        ValueError,
        match=r"random\.pt: not a readable loat_graph checkpoint "
        r"\(UnpicklingError: ",
    ) as info:
        read_checkpoint(path)
    _one_line_without_advice(str(info.value), path)


class _Payload:
    def __reduce__(self):
        return (os.system, ("echo never run",))


def test_a_file_naming_code_is_refused_without_torch_advice(tmp_path):
    path = tmp_path / "payload.pt"
    torch.save({"format": FORMAT, "version": VERSION, "x": _Payload()}, path)
    with pytest.raises(ValueError, match=r"not a readable .*UnpicklingError: .*GLOBAL") as info:
        read_checkpoint(path)
    _one_line_without_advice(str(info.value), path)


def test_empty_and_truncated_files(tmp_path):
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(
        ValueError,
        match=r"empty\.pt: not a readable loat_graph checkpoint "
        r"\(empty file\)$",
    ):
        read_checkpoint(empty)
    whole = _save(tmp_path / "whole.pt", torch.nn.Linear(3, 2)).read_bytes()
    cut = tmp_path / "cut.pt"
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ValueError, match=r"cut\.pt: not a readable .*\(RuntimeError: ") as info:
        read_checkpoint(cut)
    _one_line_without_advice(str(info.value), cut)


def test_non_finite_weights_are_refused_naming_the_first_bad_key(tmp_path):
    model = torch.nn.Sequential(torch.nn.Linear(3, 2), torch.nn.Linear(2, 2), torch.nn.Linear(2, 1))
    good = _save(tmp_path / "good.pt", model)
    assert set(read_checkpoint(good)["model"]) == set(model.state_dict())
    with torch.no_grad():
        model[1].bias[0] = float("inf")
        model[2].weight[0, 1] = float("nan")
    bad = _save(tmp_path / "bad.pt", model)
    with pytest.raises(ValueError, match=r"bad\.pt: weight '1\.bias' holds NaN or inf"):
        read_checkpoint(bad)
    with torch.no_grad():
        model[1].bias[0] = 0.0
    with pytest.raises(ValueError, match=r"weight '2\.weight' holds NaN or inf"):
        read_checkpoint(_save(tmp_path / "nan.pt", model))


@pytest.mark.parametrize("missing", ["config", "architecture", "model"])
def test_a_checkpoint_without_a_required_entry_names_it(tmp_path, missing):
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "config": {"method": "loat"},
        "architecture": {},
        "model": {},
    }
    del doc[missing]
    path = tmp_path / "partial.pt"
    torch.save(doc, path)
    with pytest.raises(ValueError, match=rf"partial\.pt: checkpoint has no '{missing}' entry"):
        read_checkpoint(path)
    with pytest.raises(ValueError, match=rf"no '{missing}' entry"):
        load_agent(path)  # a ValueError, not a KeyError from deeper down


def test_a_checkpoint_entry_of_the_wrong_type_is_named(tmp_path):
    path = tmp_path / "odd.pt"
    torch.save(
        {"format": FORMAT, "version": VERSION, "config": ["loat"], "architecture": {}, "model": {}},
        path,
    )
    with pytest.raises(
        ValueError, match=r"odd\.pt: checkpoint entry 'config' is a list, not a dict"
    ):
        read_checkpoint(path)


def test_released_checkpoints_still_read():
    paths = sorted((data_dir() / "checkpoints").glob("*.pt"))
    assert paths
    for path in paths:
        assert read_checkpoint(path)["model"]


# --- graph/io.py: load_pyg reads with weights_only=True ---


def test_load_pyg_round_trip_and_refusals(tmp_path):
    from loat_graph.graph import ZoneSettings, build_zone_graph, load_pyg, save_pyg
    from tests.graph.conftest import corridor_world

    g = build_zone_graph(*_scene_and_world(corridor_world()), ZoneSettings(n_zones=2))
    obj = load_pyg(save_pyg(g, tmp_path / "g.pt"))
    assert obj["zone"].num_nodes == 2 and obj["hetero"]["object"].names == ["Fridge", "Sink"]
    assert obj["hetero"].vocab == list(g.vocab) and obj["settings"] == g.settings
    payload = tmp_path / "payload.pt"
    torch.save({"format": "x", "zone": _Payload()}, payload)
    for path in (payload, tmp_path / "random.pt", tmp_path / "empty.pt"):
        if path.name == "random.pt":
            path.write_bytes(random.Random(1).randbytes(512))
        elif path.name == "empty.pt":
            path.write_bytes(b"")
        with pytest.raises(ValueError, match="not a readable PyG zone graph file") as info:
            load_pyg(path)
        _one_line_without_advice(str(info.value), path)
    old = tmp_path / "old.pt"  # the pickled-objects layout this package wrote before
    torch.save({**torch.load(tmp_path / "g.pt", weights_only=True), "layout": None}, old)
    with pytest.raises(ValueError, match="rebuild it with loat-build-graphs"):
        load_pyg(old)
