import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loat_graph.graph import ZoneSettings, load_graph, load_priors, load_pyg
from loat_graph.paths import conf_dir

CONF = str(conf_dir())


@pytest.mark.parametrize("graph", ["position", "hoz"])
def test_every_graph_config_composes(graph: str) -> None:
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("build_graphs", overrides=[f"graph={graph}", "zones=4", "map_prior=full"])
    settings = instantiate(cfg.graph)
    assert settings == ZoneSettings(n_zones=4, map_prior="full", method=graph, seed=0)


@pytest.mark.slow
def test_build_two_scenes(tmp_path: Path) -> None:
    from loat_graph.cli.build_graphs import run

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(
            "build_graphs",
            overrides=[
                f"out={tmp_path}",
                "names=[FloorPlan1,FloorPlan22]",
                "plot=true",
                "progress=false",
            ],
        )
    summary = run(cfg)
    assert summary["n_scenes"] == 2 and summary["priors"] == {"kitchen": ["FloorPlan1"]}
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert [r["scene"] for r in on_disk["scenes"]] == ["FloorPlan1", "FloorPlan22"]
    g = load_graph(tmp_path / "graphs" / "FloorPlan1.json")
    assert g.n_zones == 8 and g.settings["map_prior"] == "landmarks"
    assert on_disk["scenes"][0]["nodes"] == 2 + 8 + len(
        g.object_zone
    )  # scene, room, zones, objects
    assert load_pyg(tmp_path / "graphs" / "FloorPlan22.pt")["zone"].num_nodes == 8
    assert load_priors(tmp_path / "priors.json")["kitchen"].scenes == ("FloorPlan1",)
    assert (tmp_path / "plots" / "FloorPlan1.png").stat().st_size < 200_000
