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


def test_train_yaml_declares_exactly_the_run_settings_with_their_defaults():
    """conf/train.yaml's plain keys are RunConfig's plain fields (the CLI reads that list), and
    each literal value is the field's default: a setting is declared by its dataclass field, and
    the YAML line that documents it cannot drift (names, out_dir are interpolations)."""
    from dataclasses import fields

    import yaml

    from loat_graph.a3c.config import GROUP_FIELDS, RunConfig, plain_fields

    doc = yaml.safe_load((CONF / "train.yaml").read_text())
    cli_only = {"defaults", "hydra", "scenes", "graphs"}  # read by the CLI, not by RunConfig
    groups = set(GROUP_FIELDS.values())
    declared = {k for k in doc if k not in cli_only and k not in groups}
    # ``method`` is set by the conf/method group (package _global_), its default chosen there
    assert declared | {"method"} == set(plain_fields())
    assert {"method": "zone"} in doc["defaults"]
    defaults = {f.name: f.default for f in fields(RunConfig)}
    for key in sorted(declared):
        value = doc[key]
        if isinstance(value, str) and "${" in value:
            continue
        assert value == defaults[key], f"train.yaml {key}: {value!r}, RunConfig: {defaults[key]!r}"
    # lowlevel is a node whose keys are LowLevelConfig's, with its defaults
    from dataclasses import asdict

    from loat_graph.a3c.config import LowLevelConfig

    assert doc["lowlevel"] == asdict(LowLevelConfig())


@pytest.mark.parametrize("name", names("algo"))
def test_algo_yaml_declares_exactly_its_dataclass_fields_with_their_defaults(name):
    """conf/algo/<name>.yaml lists the fields of its dataclass (loat_graph.a3c.config.ALGOS) and
    documents their defaults: the YAML cannot drift from the dataclass that validates it."""
    from dataclasses import fields

    import yaml

    from loat_graph.a3c.config import ALGOS

    doc = yaml.safe_load((CONF / "algo" / f"{name}.yaml").read_text())
    cls = ALGOS[doc["name"]]
    assert set(doc) - {"_target_"} == {f.name for f in fields(cls)}
    defaults = {f.name: f.default for f in fields(cls)}
    for key, value in doc.items():
        if key != "_target_":
            assert value == defaults[key], f"algo/{name}.yaml {key}: {value!r} != {defaults[key]!r}"


@pytest.mark.parametrize("name", names("model"))
def test_model_yaml_declares_exactly_policy_config_with_its_defaults(name):
    from dataclasses import fields

    import yaml

    from loat_graph.policy.build import PolicyConfig

    doc = yaml.safe_load((CONF / "model" / f"{name}.yaml").read_text())
    assert set(doc) - {"_target_"} == {f.name for f in fields(PolicyConfig)}
    for f in fields(PolicyConfig):
        assert doc[f.name] == f.default, f"model/{name}.yaml {f.name}: {doc[f.name]!r}"
