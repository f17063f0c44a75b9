"""The run's detector in the batched zone environment and in the run's typed config: batched
evaluation meets the same noise as ``loat-eval``'s agent, episode by episode; ``detector`` is
recorded in ``config.json`` and checkpoints, old files load as exact, a resume with another
detector is refused naming the key."""

from __future__ import annotations

import json

import pytest
import torch

from loat_graph.a3c import trainer
from loat_graph.a3c.config import A2CConfig, RunConfig
from loat_graph.a3c.zone_method import ZoneMethod
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import run_episodes
from loat_graph.policy.agent import PolicyAgent
from loat_graph.policy.build import PolicyConfig, build_policy
from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.vec_zone_env import ZoneTables, evaluate_vec
from loat_graph.sim.detector import NoiseModel
from loat_graph.sim.visibility import DetectorConfig
from loat_graph.sim.world import load_world
from loat_graph.validation import SettingError

NOISY = DetectorConfig(noise=NoiseModel(look_alike_rate=0.3, clutter_rate=2e-3))


def _outcomes(results):
    return [(r.id, r.success, r.steps, r.false_done) for r in results]


@pytest.mark.parametrize("seed", [0, 7])
def test_batched_evaluation_meets_loat_evals_noise(seed):
    episodes = load_episodes(suite_episode_file("small", "val"))[::40]
    torch.manual_seed(3)
    model = build_policy(PolicyConfig(affinity="none")).eval()
    graphs = SceneGraphs()
    worlds = [load_world(n, NOISY) for n in sorted({e.scene for e in episodes})]
    batched = evaluate_vec(model, ZoneTables(worlds, graphs), episodes, n=8, seed=seed)
    agent = run_episodes(PolicyAgent(model, graphs), episodes, seed, NOISY, progress=False)
    assert _outcomes(batched) == _outcomes(agent)
    assert any(r.false_done for r in batched)  # the noise reaches the Done
    exact = run_episodes(PolicyAgent(model, graphs), episodes, seed, progress=False)
    assert _outcomes(exact) != _outcomes(agent)


def test_validation_uses_the_runs_detector():
    episodes = load_episodes(suite_episode_file("small", "val"))[5::50]
    cfg = RunConfig(algo=A2CConfig(backend="single"), detector=NOISY)
    method = ZoneMethod(cfg)
    method.prepare([], episodes)
    assert method.tables.detections is not None
    torch.manual_seed(1)
    model = build_policy(cfg.policy).eval()
    agent = method.make_agent(model)
    expected = run_episodes(agent, episodes, 0, NOISY, progress=False)
    assert _outcomes(method.evaluate_batched(model, episodes, n=8)) == _outcomes(expected)


def test_detector_is_a_run_setting_and_old_configs_are_exact():
    cfg = RunConfig(detector=NOISY)
    doc = json.loads(json.dumps(cfg.to_dict()))
    assert doc["detector"]["noise"]["look_alike_rate"] == 0.3
    assert RunConfig.from_dict(doc) == cfg
    del doc["detector"]  # config.json and checkpoints from before the field
    assert RunConfig.from_dict(doc).detector == DetectorConfig()
    doc["detector"] = {"noise": {"recal": 0.9}}
    with pytest.raises(SettingError, match="detector.noise.recal"):
        RunConfig.from_dict(doc)
    with pytest.raises(SettingError, match="detector"):
        RunConfig(detector="realistic")


def test_loat_train_records_the_detector(tmp_path):
    from hydra import compose, initialize_config_module

    from loat_graph.cli.train import run_config

    with initialize_config_module("loat_graph.conf", version_base="1.3"):
        cfg = compose(
            "train", overrides=["experiment=hoz", "name=t", "algo=a2c", "detector=realistic"]
        )
    rc = run_config(cfg)
    assert rc.detector == DetectorConfig(noise=NoiseModel())
    trainer.write_config(RunConfig(out_dir=str(tmp_path), detector=rc.detector))
    written = json.loads((tmp_path / "config.json").read_text())
    assert RunConfig.from_dict(written).detector == rc.detector


def test_resume_with_another_detector_is_refused(tmp_path):
    algo = A2CConfig(backend="single", envs_per_worker=4)
    exact = RunConfig(out_dir=str(tmp_path), val_episodes=4, algo=algo, resume=True)
    s = trainer.setup(exact)
    run = trainer.Run(s, torch.optim.Adam(s.model.parameters()))
    run.save("last.pt")
    noisy = RunConfig(out_dir=str(tmp_path), val_episodes=4, algo=algo, resume=True, detector=NOISY)
    s2 = trainer.setup(noisy)
    with pytest.raises(ValueError, match="detector: the run was trained with the exact detector"):
        trainer.Run(s2, torch.optim.Adam(s2.model.parameters())).restore()
    assert trainer.Run(s, torch.optim.Adam(s.model.parameters())).restore()  # same: resumes
