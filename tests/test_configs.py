"""Every config file composes (lightning-hydra-template's habit), and its parts instantiate."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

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


def _train(*overrides: str):
    with initialize_config_dir(str(CONF), version_base="1.3"):
        return compose("train", overrides=["name=x", *overrides])


@pytest.mark.parametrize("algo", ["a3c", "a2c", "ppo"])
def test_composed_train_config_is_the_dataclass_defaults(algo):
    """With no experiment, the composed settings are the dataclasses' own defaults: a setting is
    declared once, by its field (the schema is generated from it, conf/schema.py)."""
    from dataclasses import fields

    from loat_graph.a3c.config import ALGOS, LowLevelConfig, RunConfig, algo_config, plain_fields
    from loat_graph.graph import ZoneSettings
    from loat_graph.policy.build import PolicyConfig
    from loat_graph.sim.visibility import DetectorConfig

    cfg = _train(f"algo={algo}")
    assert algo_config(OmegaConf.to_container(cfg.algo)) == ALGOS[algo]()
    assert instantiate(cfg.model) == PolicyConfig()
    assert instantiate(cfg.zones) == ZoneSettings()
    assert instantiate(cfg.detector) == DetectorConfig()
    assert LowLevelConfig(**cfg.lowlevel) == LowLevelConfig()
    defaults = {f.name: f.default for f in fields(RunConfig)}
    for key in plain_fields():
        if key not in ("name", "out_dir"):  # interpolations of the experiment's name
            assert cfg[key] == defaults[key], key


def test_a_new_dataclass_field_is_a_setting_with_nothing_else_to_edit(monkeypatch):
    """The schema is read from the dataclass: a field added there composes, and overrides, with
    no YAML line (this would fail with the hand-written lists the configs had before)."""
    from dataclasses import field, make_dataclass

    from hydra.core.config_store import ConfigStore

    from loat_graph.a3c import config
    from loat_graph.conf import schema

    extended = make_dataclass(
        "PPOConfig",
        [("new_setting", float, field(default=0.25))],
        bases=(config.PPOConfig,),
        frozen=True,
    )
    monkeypatch.setitem(config.ALGOS, "ppo", extended)
    node = schema.nodes()[("schema/algo", "ppo")]
    assert node["new_setting"] == 0.25 and node["clip"] == config.PPOConfig.clip
    store = ConfigStore.instance()
    try:
        store.store(group="schema/algo", name="ppo", node=node)
        cfg = _train("algo=ppo", "algo.new_setting=0.5")
        algo = config.algo_config(OmegaConf.to_container(cfg.algo))
        assert isinstance(algo, extended) and algo.new_setting == 0.5
    finally:
        monkeypatch.undo()
        store.store(group="schema/algo", name="ppo", node=schema.nodes()[("schema/algo", "ppo")])


def test_overrides_reach_nested_presets_and_unknown_keys_are_refused():
    from hydra.errors import ConfigCompositionException

    cfg = _train("detector=realistic", "detector.noise.recall=0.9", "algo=ppo", "algo.clip=0.1")
    assert instantiate(cfg.detector).noise.recall == 0.9
    assert cfg.algo.clip == 0.1
    with pytest.raises(ConfigCompositionException, match="algo.lrr"):
        _train("algo.lrr=1")
    with pytest.raises(ConfigCompositionException, match="algo.clip"):
        _train("algo=a2c", "algo.clip=0.1")  # a PPO setting on A2C


def _schema_base(doc: dict) -> tuple[str, str] | None:
    """The schema node a YAML file extends (``- /schema/<group>@_here_: <name>``)."""
    for entry in doc.get("defaults") or []:
        if isinstance(entry, dict):
            for key, value in entry.items():
                if key.startswith("/schema") and key.endswith("@_here_"):
                    return key[1:].removesuffix("@_here_"), value
    return None


CONFIG_FILES = sorted(p.relative_to(CONF) for p in CONF.rglob("*.yaml"))


@pytest.mark.parametrize("path", CONFIG_FILES, ids=str)
def test_yaml_files_set_only_what_differs_from_the_schema(path):
    """A YAML file that extends a schema node must not restate a default (the declaration lives
    in the dataclass; a restated value would drift from it unnoticed)."""
    import yaml

    from loat_graph.conf.schema import nodes

    doc = yaml.safe_load((CONF / path).read_text()) or {}
    base = _schema_base(doc)
    if base is None:
        return
    schema = nodes()[base]
    for key, value in doc.items():
        if key in ("defaults", "_target_") or isinstance(value, str) and "${" in value:
            continue
        if key not in schema:  # a key only this file declares (train.yaml's scenes, graphs)
            continue
        assert value != schema[key], f"{path}: {key}: {value!r} restates the default"


def test_every_group_option_extends_the_schema():
    """Options of the dataclass-backed groups extend their schema node (none re-declares it)."""
    import yaml

    for group in ("algo", "model", "zone_graph", "agent", "graph"):
        for path in (CONF / group).glob("*.yaml"):
            doc = yaml.safe_load(path.read_text())
            assert _schema_base(doc), f"{path.relative_to(CONF)} does not extend /schema"


def test_composed_eval_reperception_is_the_dataclass_defaults():
    from loat_graph.sim.detector_confirm import Reperception

    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("eval", overrides=["reperception.confirm_views=2"])
    assert Reperception(**cfg.reperception) == Reperception(confirm_views=2)
