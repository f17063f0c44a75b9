"""``loat-train``: train a zone-subgoal policy with A3C from Hydra configs."""

from __future__ import annotations

import json
import sys

import hydra
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from loat_graph.a3c.config import (
    LowLevelConfig,
    RunConfig,
    algo_config,
    plain_fields,
    settings_of,
)
from loat_graph.a3c.trainer import TrainingStopped, train
from loat_graph.cli.overrides import accepts_suite_files
from loat_graph.conf.schema import register as register_schema
from loat_graph.numerics import restart_pinned
from loat_graph.policy.graphs import use_graphs
from loat_graph.scenes import scene_file_setting, use_scene_file
from loat_graph.suites import suite_from_config


def _instantiate(node: DictConfig, key: str):  # noqa: ANN202 - the typed settings of a group
    """Hydra's ``instantiate``, its wrapped error unwrapped to the dataclass's own one line."""
    try:
        return instantiate(node)
    except Exception as exc:  # Hydra wraps the dataclass's own ValueError
        cause = exc.__cause__
        if isinstance(cause, ValueError):  # SettingError included: its key is the full key
            raise cause.with_traceback(None) from None
        raise ValueError(f"{key}: {' '.join(str(cause or exc).split())}") from None


def run_config(cfg: DictConfig) -> RunConfig:
    """Typed settings from the composed config, validated by type and range before anything
    runs; a ``ValueError`` whose message starts with the full key (``algo.lr: must be > 0,
    got -1.0``)."""
    if cfg.get("name") in (None, "None", "null"):
        raise ValueError(
            "no experiment chosen: pass experiment=<name> (conf/experiment/) or name=..."
        )
    policy, zones = _instantiate(cfg.model, "model"), _instantiate(cfg.zones, "zones")
    algo = algo_config(OmegaConf.to_container(cfg.algo, resolve=True))
    container = OmegaConf.to_container(cfg, resolve=True)
    missing = [k for k in plain_fields() if k not in container]
    if missing:  # a RunConfig field that conf/train.yaml does not declare
        raise ValueError(f"{missing[0]}: not in the composed config (conf/train.yaml)")
    plain = {k: container[k] for k in plain_fields()}
    lowlevel = LowLevelConfig(**settings_of(LowLevelConfig, container["lowlevel"], "lowlevel."))
    detector = _instantiate(cfg.detector, "detector")  # conf/detector: exact by default
    suite = suite_from_config(cfg.suite)  # shipped, suite=FILE.yaml or on hydra.searchpath
    if cfg.get("graphs") and plain["zone_variants"] > 1:
        raise ValueError(
            f"zone_variants: {plain['zone_variants']} clusters the training rooms anew with other "
            f"seeds, which a prebuilt graphs={cfg.graphs} folder does not hold; drop one of them"
        )
    return RunConfig(
        suite=suite.name,
        policy=policy,
        algo=algo,
        graph=zones,
        lowlevel=lowlevel,
        detector=detector,
        **plain,
    )


register_schema()  # the settings' schema, from the dataclasses (loat_graph/conf/schema.py)


@accepts_suite_files("loat-train")  # suite=/path/my_suite.yaml
@hydra.main(version_base="1.3", config_path="pkg://loat_graph.conf", config_name="train")
def main(cfg: DictConfig) -> None:
    try:
        rc = run_config(cfg)
        restart_pinned(rc.numerics)  # numerics=portable: torch must read the pins from its start
    except ValueError as exc:
        print(f"loat-train: {exc}", file=sys.stderr)
        sys.exit(2)
    try:  # config.json is written once the run has started cleanly (setup and resume done)
        # scenes=FILE: the scene file of every world; graphs=DIR: zone graphs built by
        # loat-build-graphs with the run's zone settings (checked before anything starts).
        with (
            use_scene_file(scene_file_setting(cfg.get("scenes"))),
            use_graphs(cfg.get("graphs"), rc.graph),
        ):
            summary = train(rc)
    except (FileNotFoundError, ValueError) as exc:
        print(f"loat-train: {exc}", file=sys.stderr)
        sys.exit(2)
    except TrainingStopped as exc:  # a fault, not a user error: one line, exit 1
        print(f"loat-train: {exc}", file=sys.stderr)
        sys.exit(1)
    print(
        json.dumps(
            {
                k: summary[k]
                for k in ("name", "decisions", "episodes", "best_val_spl", "checkpoint")
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
