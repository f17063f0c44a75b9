"""``loat-train``: train a zone-subgoal policy with A3C from Hydra configs."""

from __future__ import annotations

import json
import sys

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from loat_graph.a3c.config import LowLevelConfig, RunConfig, algo_config
from loat_graph.a3c.trainer import train, write_config


def run_config(cfg: DictConfig) -> RunConfig:
    """Typed settings from the composed config; errors name the key."""
    if cfg.get("name") in (None, "None", "null"):
        raise ValueError("no experiment chosen: pass experiment=<name> (conf/experiment/) or name=...")
    try:
        policy, zones = instantiate(cfg.model), instantiate(cfg.zones)
        algo = algo_config(OmegaConf.to_container(cfg.algo, resolve=True))
    except Exception as exc:  # Hydra wraps the dataclass's own ValueError
        raise ValueError(f"bad training config: {exc}") from None
    keys = ("name", "out_dir", "seed", "method", "look_around", "use_prior", "init_checkpoint",
            "train_only_fusion", "eval_every", "val_suites", "val_episodes", "checkpoint_every",
            "log_every_episodes", "resume", "progress")
    plain = {k: OmegaConf.to_container(cfg, resolve=True)[k] for k in keys}
    if plain["val_suites"] is not None:
        plain["val_suites"] = tuple(plain["val_suites"])
    lowlevel = LowLevelConfig(**OmegaConf.to_container(cfg.lowlevel, resolve=True))
    return RunConfig(suite=cfg.suite.name, policy=policy, algo=algo, graph=zones,
                     lowlevel=lowlevel, **plain)


@hydra.main(version_base="1.3", config_path="pkg://loat_graph.conf", config_name="train")
def main(cfg: DictConfig) -> None:
    try:
        rc = run_config(cfg)
    except ValueError as exc:
        print(f"loat-train: {exc}", file=sys.stderr)
        sys.exit(2)
    write_config(rc)
    try:
        summary = train(rc)
    except (FileNotFoundError, ValueError) as exc:
        print(f"loat-train: {exc}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps({k: summary[k] for k in ("name", "decisions", "episodes", "best_val_spl",
                                              "checkpoint")}, indent=1))


if __name__ == "__main__":
    main()
