"""``loat-eval``: evaluate an agent or a trained checkpoint on committed or user episodes."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from loat_graph.cli.exits import run_or_exit
from loat_graph.cli.overrides import accepts_suite_files
from loat_graph.conf.schema import register as register_schema
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.eval.evaluate import evaluate, markdown_table
from loat_graph.host import host_info
from loat_graph.io import atomic_write_json
from loat_graph.metrics import LONG_TRIAL, results_to_json
from loat_graph.numerics import NUMERICS, restart_pinned, use_numerics
from loat_graph.policy.graphs import use_graphs
from loat_graph.policy.walks import WALK_GOALS
from loat_graph.scenes import default_scene_file, scene_file_setting, use_scene_file
from loat_graph.suites import suite_from_config
from loat_graph.validation import at_least, check_call, check_value, one_of

log = logging.getLogger(__name__)


def build_agent(cfg: DictConfig):  # noqa: ANN201 - any Agent
    if cfg.get("checkpoint"):
        from loat_graph.a3c.method import load_agent

        return load_agent(Path(cfg.checkpoint)), f"checkpoint:{Path(cfg.checkpoint).name}"
    target = OmegaConf.select(cfg, "agent._target_", default="?")
    settings = OmegaConf.to_container(cfg.agent, resolve=True)
    settings.pop("_target_", None)
    check_call(get_class(target), settings, "agent.")  # agent.search_cost=abc: one line, exit 2
    return instantiate(cfg.agent), target.rsplit(".", 1)[-1]


def split_agent_spec(spec: str) -> tuple[str, list[str]]:
    """``CONF+KEY=VALUE+...`` (a loat-eval agent with overrides, as scripts spell a method) ->
    (CONF, [KEY=VALUE, ...]); a ``ValueError`` naming ``spec`` when an override is not
    KEY=VALUE."""
    conf, *sets = spec.split("+")
    if not conf or any("=" not in kv or kv.startswith("=") for kv in sets):
        raise ValueError(f"{spec!r}: expected NAME[+KEY=VALUE...]")
    return conf, sets


def agent_from_overrides(overrides: list[str] | tuple[str, ...]):  # noqa: ANN201 - any Agent
    """The agent ``loat-eval OVERRIDES...`` evaluates (``agent=NAME`` or ``checkpoint=PATH`` and
    more KEY=VALUE), its ``walk_goal`` applied: what scripts call to build a method spelled as
    loat-eval arguments (``scripts/paired_test.py``, ``scripts/robustness.py``)."""
    from loat_graph.conf.schema import compose

    cfg = compose("eval", list(overrides))
    agent = build_agent(cfg)[0]
    apply_walk_goal(agent, cfg.get("walk_goal"))
    return agent


def apply_reperception(agent, settings: DictConfig | None) -> None:  # noqa: ANN001 - any Agent
    """``reperception.confirm_views=2 reperception.forget_after=2`` (conf/eval.yaml's
    ``reperception``, off by default): re-perception for a zone agent
    (``loat_graph.sim.detector_confirm.Reperception``; docs/detectors.md). The default (off)
    is accepted for every agent; anything else only for zone agents."""
    if not settings:
        return
    from loat_graph.policy.agent import ZoneAgent
    from loat_graph.sim.detector_confirm import Reperception

    values = OmegaConf.to_container(settings, resolve=True)
    unknown = sorted(set(values) - set(Reperception.__dataclass_fields__))
    if unknown:
        raise ValueError(
            f"reperception.{unknown[0]}: not a setting (its settings: "
            f"{sorted(Reperception.__dataclass_fields__)})"
        )
    rp = Reperception(**values)
    if not isinstance(agent, ZoneAgent):
        if rp == Reperception():
            return
        raise ValueError(
            f"reperception: zone agents only ({type(agent).__name__} issues its own Done)"
        )
    agent.reperception = rp


def apply_walk_goal(agent, walk_goal: str | None) -> None:  # noqa: ANN001 - any Agent
    """``walk_goal=anchor|pose_model|pose_model_ties|near|near_best`` (conf/eval.yaml, null:
    the agent's own, a checkpoint's run setting or ``anchor``): where a zone agent's walks to
    zones end and the paths they take (``loat_graph.policy.walks``). ``anchor`` is accepted
    for every agent, the others only for zone agents."""
    if walk_goal is None:
        return
    from loat_graph.policy.agent import ZoneAgent

    if not isinstance(agent, ZoneAgent):
        if walk_goal == "anchor":
            return
        raise ValueError(
            f"walk_goal={walk_goal}: zone agents only ({type(agent).__name__} does not walk to "
            "zones)"
        )
    agent.walk_goal = walk_goal


def check_settings(cfg: DictConfig) -> None:
    """The run's own settings, by type and range, before anything is loaded; a ``ValueError``
    whose message starts with the key (``limit: must be >= 1, got -3``)."""
    check_value("limit", cfg.limit, int | None, at_least(1))
    check_value("n_boot", cfg.n_boot, int, at_least(0))
    check_value("long_only", cfg.long_only, bool)
    check_value("seed", cfg.seed, int, at_least(0))
    check_value("progress", cfg.progress, bool)
    check_value("split", cfg.split, str, one_of(("val", "test")))
    check_value("walk_goal", cfg.get("walk_goal"), str | None, one_of(WALK_GOALS))
    check_value("numerics", cfg.numerics, str, one_of(NUMERICS))


def run(cfg: DictConfig) -> dict:
    """Evaluate; ``scenes=FILE`` (the scene file every world is read from) and ``graphs=DIR``
    (zone graphs written by ``loat-build-graphs``) hold for the whole run."""
    check_settings(cfg)
    restart_pinned(cfg.numerics)  # numerics=portable: torch must read the pins from its start
    use_numerics(cfg.numerics)
    scene_file = scene_file_setting(cfg.get("scenes"))
    with use_scene_file(scene_file), use_graphs(cfg.get("graphs")):
        return _run(cfg)


def _run(cfg: DictConfig) -> dict:
    if cfg.episodes:
        path = Path(cfg.episodes)
    else:  # a shipped suite's committed file, or generated and cached on first use
        path = suite_episode_file(suite_from_config(cfg.suite), cfg.split)
    if not path.exists():
        raise FileNotFoundError(
            f"episode file {path} not found (suite={cfg.suite.name}, "
            f"split={cfg.split}); see scripts/make_episodes.py"
        )
    episodes = load_episodes(path)
    if cfg.long_only:
        episodes = [e for e in episodes if e.shortest_path >= LONG_TRIAL]
    if cfg.limit is not None:
        episodes = episodes[: cfg.limit]
    agent, name = build_agent(cfg)
    apply_reperception(agent, cfg.get("reperception"))
    apply_walk_goal(agent, cfg.get("walk_goal"))
    detector = instantiate(cfg.detector)
    summary, results = evaluate(
        agent, episodes, seed=cfg.seed, detector=detector, n_boot=cfg.n_boot, progress=cfg.progress
    )
    print(f"\n{path.name}: {len(episodes)} episodes\n")
    print(markdown_table({name: summary}, with_ci=cfg.n_boot > 0))
    out = {
        "method": name,
        "episodes_file": str(path),
        "scene_file": str(default_scene_file()),
        **summary,
        "config": OmegaConf.to_container(cfg, resolve=True),
        "host": host_info(),  # the machine and the kernels (numerics) the outcomes came from
        "episodes": results_to_json(results),
    }
    if cfg.output:
        atomic_write_json(cfg.output, out)
        print(f"\nwrote {cfg.output}")
    return out


register_schema()  # the settings' schema, from the dataclasses (loat_graph/conf/schema.py)


@accepts_suite_files("loat-eval")  # suite=/path/my_suite.yaml
@hydra.main(version_base="1.3", config_path="pkg://loat_graph.conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    run_or_exit("loat-eval", run, cfg)


if __name__ == "__main__":
    main()
