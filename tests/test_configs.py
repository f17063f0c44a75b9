"""Every config file composes (lightning-hydra-template's habit), and its parts instantiate."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loat_graph.a3c.registry import METHODS
from loat_graph.paths import conf_dir

CONF = conf_dir()


def names(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize("agent", names("agent"))
def test_eval_composes_with_every_agent(agent):
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("eval", overrides=[f"agent={agent}"])
    assert cfg.agent._target_


@pytest.mark.parametrize("experiment", names("experiment"))
@pytest.mark.parametrize("debug", [None, "tiny"])
def test_train_composes_with_every_experiment(experiment, debug):
    overrides = [f"experiment={experiment}"] + ([f"debug={debug}"] if debug else [])
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    instantiate(cfg.algo)
    instantiate(cfg.model)
    instantiate(cfg.zones)
    assert cfg.method in METHODS


@pytest.mark.parametrize("suite", names("suite"))
def test_suites_compose(suite):
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("eval", overrides=[f"suite={suite}"])
    assert cfg.suite.targets


def test_every_top_level_config_composes():
    tops = sorted(p.stem for p in Path(CONF).glob("*.yaml"))
    assert {"eval", "train"} <= set(tops)
    for top in tops:
        with initialize_config_dir(str(CONF), version_base="1.3"):
            compose(top)
