"""Every conf/affinity file composes and its components instantiate (without the real model)."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loat_graph.affinity import AffinityFusion, ExperientialAffinity, TableWithFallback
from loat_graph.paths import conf_dir

CONF = conf_dir()
FILES = sorted(p.stem for p in (CONF / "affinity").glob("*.yaml"))


@pytest.mark.parametrize("name", FILES)
def test_compose(name):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(overrides=[f"+affinity={name}"]).affinity
    assert cfg.fusion.mode in ("learned", "ea", "ga")
    fusion = instantiate(cfg.fusion)(state_dim=8)
    assert isinstance(fusion, AffinityFusion)
    if name == "paraphrase":  # its cache is built where a model hub is reachable
        assert cfg.encoder.model_name == "paraphrase-MiniLM-L6-v2"
        return
    encoder = instantiate(cfg.encoder)
    relevance = instantiate(cfg.relevance)
    assert isinstance(relevance, TableWithFallback)
    assert relevance.relevance("Apple", ["Fridge", "Toilet"]).tolist() == [1.0, 0.0]
    ea = instantiate(cfg.experiential)(embed_dim=encoder.dim)
    assert isinstance(ea, ExperientialAffinity)
    e = torch.as_tensor(encoder.embed(["Apple", "Fridge", "Toilet"]))
    a_e = ea(e[:1], e[1:], torch.tensor([[True, True]]))
    assert a_e.shape == (1, 2)
    expected = {"loat": "learned", "ea_only": "ea", "ga_only": "ga"}[name]
    assert fusion.mode == expected
