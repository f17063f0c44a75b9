"""``loat-eval``: evaluate an agent or a trained checkpoint on committed or user episodes."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import evaluate, markdown_table
from loat_graph.io import atomic_write_json
from loat_graph.metrics import LONG_TRIAL, results_to_json

log = logging.getLogger(__name__)


def build_agent(cfg: DictConfig):  # noqa: ANN201 - any Agent
    if cfg.get("checkpoint"):
        from loat_graph.policy.checkpoint import load_agent

        return load_agent(Path(cfg.checkpoint)), f"checkpoint:{Path(cfg.checkpoint).name}"
    name = OmegaConf.select(cfg, "agent._target_", default="?").rsplit(".", 1)[-1]
    return instantiate(cfg.agent), name


def run(cfg: DictConfig) -> dict:
    path = Path(cfg.episodes) if cfg.episodes else suite_episode_file(cfg.suite.name, cfg.split)
    if not path.exists():
        raise FileNotFoundError(f"episode file {path} not found (suite={cfg.suite.name}, "
                                f"split={cfg.split}); see scripts/make_episodes.py")
    episodes = load_episodes(path)
    if cfg.long_only:
        episodes = [e for e in episodes if e.shortest_path >= LONG_TRIAL]
    if cfg.limit:
        episodes = episodes[: int(cfg.limit)]
    agent, name = build_agent(cfg)
    detector = instantiate(cfg.detector)
    summary, results = evaluate(agent, episodes, seed=int(cfg.seed), detector=detector,
                                n_boot=int(cfg.n_boot), progress=bool(cfg.progress))
    print(f"\n{path.name}: {len(episodes)} episodes\n")
    print(markdown_table({name: summary}, with_ci=int(cfg.n_boot) > 0))
    out = {"method": name, "episodes_file": str(path), **summary,
           "config": OmegaConf.to_container(cfg, resolve=True),
           "episodes": results_to_json(results)}
    if cfg.output:
        atomic_write_json(cfg.output, out)
        print(f"\nwrote {cfg.output}")
    return out


@hydra.main(version_base="1.3", config_path="pkg://loat_graph.conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    try:
        run(cfg)
    except (FileNotFoundError, ValueError) as exc:
        print(f"loat-eval: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
