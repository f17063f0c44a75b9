"""The low-level experiments compose into typed run configs that choose LowLevelMethod."""

import pytest
from hydra import compose, initialize_config_dir

from loat_graph.a3c.method import method_class
from loat_graph.cli.train import run_config
from loat_graph.lowlevel.method import LowLevelMethod
from loat_graph.paths import conf_dir


@pytest.mark.parametrize(("experiment", "subgoal"), [("savn", False), ("hoz_lowlevel", True)])
def test_experiment_composes(experiment, subgoal):
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(
            "train", overrides=[f"experiment={experiment}", "name=x"], return_hydra_config=False
        )
    rc = run_config(cfg)
    assert method_class(rc.method) is LowLevelMethod
    assert rc.lowlevel.subgoal is subgoal and rc.lowlevel.hidden == 128
    assert rc.algo.rollout == 20 and rc.use_prior
    assert rc.algo.name == "ppo" and rc.algo.lr == 3e-4  # the batched trainer by default
