"""Settings are validated by type and range before anything runs, each error naming the full
key (issue 11, item 5); a checkpoint names its method from a fixed table (item 4). The probes of
the issue run as ``loat-train`` / ``loat-eval`` subprocesses where the whole path matters (one
line, exit 2, no traceback, nothing written), and through the config functions for the rest."""

import dataclasses
import json
import subprocess
import sys
import typing

import pytest
import torch
from hydra import compose, initialize_config_dir

from loat_graph.a3c.config import (
    A2CConfig,
    A3CConfig,
    LowLevelConfig,
    PPOConfig,
    RunConfig,
    algo_config,
)
from loat_graph.a3c.method import load_agent, method_class
from loat_graph.a3c.zone_method import ZoneMethod
from loat_graph.cli.evaluate import check_settings
from loat_graph.cli.train import run_config
from loat_graph.episodes import load_episodes, suite_episode_file
from loat_graph.io import atomic_write_json, read_json
from loat_graph.lowlevel.method import LowLevelMethod
from loat_graph.paths import conf_dir
from loat_graph.policy.build import PolicyConfig
from loat_graph.policy.checkpoint import FORMAT, VERSION
from loat_graph.validation import SettingError


def cli(module: str, *args: str):
    return subprocess.run(
        [sys.executable, "-m", f"loat_graph.cli.{module}", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def one_line_exit_2(p: subprocess.CompletedProcess, prog: str, expected: str) -> None:
    assert p.returncode == 2, p.stderr[-2000:]
    assert p.stderr.strip() == f"{prog}: {expected}", p.stderr[-2000:]
    assert "Traceback" not in p.stderr + p.stdout


def train_cfg(*overrides: str) -> RunConfig:
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        return run_config(compose("train", overrides=["experiment=hoz", "name=x", *overrides]))


def eval_cfg(*overrides: str) -> None:
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        check_settings(compose("eval", overrides=list(overrides)))


# -- the probes, end to end ------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["algo.lr=abc"], "algo.lr: expected a finite number, got 'abc'"),
        (["algo.workers=abc"], "algo.workers: expected an integer, got 'abc'"),
        (["eval_every=0", "resume=true"], "eval_every: must be >= 1, got 0"),
        (
            ["algo=ppo", "zone_variants=2", "graphs=/no/such/graphs"],
            "zone_variants: 2 clusters the training rooms anew with other seeds, which a "
            "prebuilt graphs=/no/such/graphs folder does not hold; drop one of them",
        ),
        (
            ["zone_variants=2"],
            "zone_variants: is an augmentation of the zone method's algo=a2c|ppo, not of "
            "method=zone algo=a3c",
        ),
    ],
)
def test_loat_train_refuses_bad_settings_before_any_worker(args, expected, tmp_path):
    out = tmp_path / "run"
    p = cli("train", "experiment=hoz", "algo.total_decisions=50", *args, f"out_dir={out}")
    one_line_exit_2(p, "loat-train", expected)
    assert not out.exists()  # no config.json, no best.pt: nothing started


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["long_only=maybe"], "long_only: expected true or false, got 'maybe'"),
        (["limit=-3"], "limit: must be >= 1, got -3"),
    ],
)
def test_loat_eval_refuses_bad_settings(args, expected):
    p = cli("evaluate", "agent=random", "suite=small", "split=val", "progress=false", *args)
    one_line_exit_2(p, "loat-eval", expected)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (
            ["agent=potential", "agent.search_cost=abc"],
            "agent.search_cost: expected a finite number, got 'abc'",
        ),
        (
            ["agent=llm_greedy", "agent.look_around=3"],
            "agent.look_around: expected true or false, got 3",
        ),
        (["agent=oracle_zone", "agent.depth=1.5"], "agent.depth: expected an integer, got 1.5"),
    ],
)
def test_loat_eval_checks_agent_settings_by_their_annotations(args, expected):
    """Agent keywords are settings too (conf/schema.py reads them from the signature); a bad
    value is one line naming the key, not a trace from inside the agent."""
    p = cli("evaluate", "suite=small", "split=val", "limit=2", "progress=false", *args)
    one_line_exit_2(p, "loat-eval", expected)


def test_loat_eval_refuses_an_unknown_room_type_naming_file_and_episode(tmp_path):
    doc = read_json(suite_episode_file("small", "val"))
    doc["episodes"] = doc["episodes"][:3]
    doc["episodes"][1]["room_type"] = "garage"
    path = atomic_write_json(tmp_path / "mine.json", doc)
    p = cli("evaluate", "agent=random", f"episodes={path}", "n_boot=0", "progress=false")
    one_line_exit_2(
        p,
        "loat-eval",
        f"{path}: episode #1 ({doc['episodes'][1]['id']}): key "
        "'room_type' is 'garage', not a known room type ('kitchen', 'living_room', "
        "'bedroom', 'bathroom')",
    )
    with pytest.raises(ValueError, match="episode #1 .* 'garage'"):
        load_episodes(path)


def _checkpoint_naming(tmp_path, method: str):
    config = RunConfig().to_dict()
    config["method"] = method
    path = tmp_path / "evil.pt"
    torch.save(
        {
            "format": FORMAT,
            "version": VERSION,
            "method": method,
            "config": config,
            "architecture": {},
            "model": {},
            "counters": {},
        },
        path,
    )
    return path


def test_a_checkpoint_naming_a_module_is_refused_and_nothing_is_imported(tmp_path):
    path = _checkpoint_naming(tmp_path, "this.s")
    p = cli(
        "evaluate", f"checkpoint={path}", "suite=small", "split=val", "limit=1", "progress=false"
    )
    one_line_exit_2(
        p,
        "loat-eval",
        f"{path}: bad checkpoint config: config.method: unknown "
        "method 'this.s'; known methods: zone, lowlevel",
    )
    assert "Beautiful is better than ugly" not in p.stdout + p.stderr  # `import this` never ran
    with pytest.raises(ValueError, match="unknown method 'this.s'"):
        load_agent(path)
    assert "this" not in sys.modules


def test_methods_come_from_the_table_only():
    assert method_class("zone") is ZoneMethod and method_class("lowlevel") is LowLevelMethod
    # The module paths that released checkpoints carry are aliases of the short names.
    assert method_class("loat_graph.a3c.zone_method.ZoneMethod") is ZoneMethod
    assert method_class("loat_graph.lowlevel.method.LowLevelMethod") is LowLevelMethod
    assert RunConfig(method="loat_graph.lowlevel.method.LowLevelMethod").method == "lowlevel"
    for name in ("this.s", "os.system", "loat_graph.a3c.trainer.Run", "Zone", ""):
        with pytest.raises(ValueError, match="known methods: zone, lowlevel"):
            method_class(name)
    assert train_cfg().method == "zone"
    assert train_cfg("method=lowlevel").method == "lowlevel"


# -- the rest of the probes, through the config functions ---------------------------------------


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (["algo.lr=-1"], "algo.lr: must be > 0, got -1.0"),
        (["val_episodes=-1"], "val_episodes: must be >= 1, got -1"),
        (["checkpoint_every=-5"], "checkpoint_every: must be >= 1, got -5"),
        (["eval_every=0"], "eval_every: must be >= 1, got 0"),
        (["algo=a2c", "algo.lr=abc"], "algo.lr: expected a finite number, got 'abc'"),
        (["algo=ppo", "algo.workers=abc"], "algo.workers: expected an integer, got 'abc'"),
        (
            ["algo=ppo", "algo.minibatches=8", "algo.envs_per_worker=4"],
            "algo.minibatches: must be <= algo.envs_per_worker=4, got 8",
        ),
        (["model.hidden=0"], "model.hidden: must be >= 1, got 0"),
        (["lowlevel.hidden=abc"], "lowlevel.hidden: expected an integer, got 'abc'"),
        (["val_suites=small"], "val_suites: expected a list, got 'small'"),
        (["seed=-1"], "seed: must be >= 0, got -1"),
        (["log_every_episodes=0"], "log_every_episodes: must be >= 1, got 0"),
        (["resume=maybe"], "resume: expected true or false, got 'maybe'"),
    ],
)
def test_run_config_names_the_full_key(overrides, expected):
    with pytest.raises(SettingError) as err:
        train_cfg(*overrides)
    assert str(err.value) == expected


def test_good_settings_pass_and_floats_take_integers():
    rc = train_cfg("algo.lr=1", "val_episodes=null", "val_suites=[small,hoz22]")
    assert rc.algo.lr == 1.0 and isinstance(rc.algo.lr, float)
    assert rc.val_episodes is None and rc.val_suites == ("small", "hoz22")
    assert RunConfig.from_dict(rc.to_dict()) == rc


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (["limit=-3"], "limit: must be >= 1, got -3"),
        (["limit=0"], "limit: must be >= 1, got 0"),
        (["n_boot=-5"], "n_boot: must be >= 0, got -5"),
        (["n_boot=1.5"], "n_boot: expected an integer, got 1.5"),
        (["long_only=maybe"], "long_only: expected true or false, got 'maybe'"),
        (["seed=abc"], "seed: expected an integer, got 'abc'"),
        (["split=train"], "split: expected one of ('val', 'test'), got 'train'"),
    ],
)
def test_eval_settings_name_the_key(overrides, expected):
    with pytest.raises(SettingError) as err:
        eval_cfg(*overrides)
    assert str(err.value) == expected


def test_good_eval_settings_pass():
    eval_cfg("limit=10", "n_boot=0", "long_only=true", "seed=3")
    eval_cfg()


# -- every field, by type ------------------------------------------------------------------------

PREFIX = {
    A3CConfig: "algo.",
    A2CConfig: "algo.",
    PPOConfig: "algo.",
    RunConfig: "",
    PolicyConfig: "model.",
    LowLevelConfig: "lowlevel.",
}


def _wrong_value(hint):
    """A value of the wrong type for ``hint`` (what a typo on the command line gives)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if hint is bool:
        return "maybe"
    if hint in (int, float):
        return "abc"
    if hint is str:
        return 5
    if typing.get_origin(hint) is tuple:
        return "x"
    if args:  # X | None, or a union of dataclasses
        return _wrong_value(args[0]) if len(args) == 1 else {"lr": 1}
    if dataclasses.is_dataclass(hint):
        return {"hidden": 1}
    raise AssertionError(hint)


FIELDS = [
    (cls, f.name)
    for cls in PREFIX
    for f in dataclasses.fields(cls)
    if f.name != "name" or cls is RunConfig
]  # an algo's name picks its class


@pytest.mark.parametrize(("cls", "name"), FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_every_field_is_checked_by_type(cls, name):
    hint = typing.get_type_hints(cls)[name]
    value = _wrong_value(hint)
    with pytest.raises(SettingError) as err:
        cls(**{name: value})
    assert err.value.key == PREFIX[cls] + name and repr(value) in str(err.value)


@pytest.mark.parametrize(
    ("cls", "kw", "expected"),
    [
        (A3CConfig, {"gamma": 0.0}, "algo.gamma: must be in (0, 1], got 0.0"),
        (A3CConfig, {"tau": 1.5}, "algo.tau: must be in [0, 1], got 1.5"),
        (A3CConfig, {"max_grad_norm": 0}, "algo.max_grad_norm: must be > 0, got 0.0"),
        (A3CConfig, {"entropy_coef": -0.1}, "algo.entropy_coef: must be >= 0, got -0.1"),
        (A3CConfig, {"workers": 0}, "algo.workers: must be >= 1, got 0"),
        (A3CConfig, {"total_decisions": 0}, "algo.total_decisions: must be >= 1, got 0"),
        (A3CConfig, {"max_minutes": -1}, "algo.max_minutes: must be > 0, got -1.0"),
        (A3CConfig, {"max_worker_restarts": -1}, "algo.max_worker_restarts: must be >= 0, got -1"),
        (A3CConfig, {"lr": float("nan")}, "algo.lr: expected a finite number, got nan"),
        (
            A2CConfig,
            {"envs_per_worker": 2000},
            "algo.envs_per_worker: must be in [1, 1024], got 2000",
        ),
        (A2CConfig, {"workers": 65}, "algo.workers: must be in [1, 64], got 65"),
        (PPOConfig, {"clip": 1.0}, "algo.clip: must be in (0, 1), got 1.0"),
        (PPOConfig, {"epochs": 0}, "algo.epochs: must be >= 1, got 0"),
        (PolicyConfig, {"gnn_layers": -1}, "model.gnn_layers: must be >= 0, got -1"),
        (
            PolicyConfig,
            {"fallback_threshold": 2},
            "model.fallback_threshold: must be in [-1, 1], got 2.0",
        ),
        (RunConfig, {"val_suites": ()}, "val_suites: must not be empty, got ()"),
        (RunConfig, {"out_dir": ""}, "out_dir: must not be empty, got ''"),
        (
            RunConfig,
            {"method": "this.s"},
            "method: unknown method 'this.s'; known methods: zone, lowlevel",
        ),
    ],
)
def test_ranges(cls, kw, expected):
    with pytest.raises(SettingError) as err:
        cls(**kw)
    assert str(err.value) == expected


def test_algo_config_and_from_dict_name_unknown_or_bad_keys():
    with pytest.raises(ValueError, match=r"^algo\.lrr: not a setting of algo=a3c"):
        algo_config({"name": "a3c", "lrr": 1})
    doc = json.loads(json.dumps(RunConfig().to_dict()))  # lists, as a JSON config holds them
    assert RunConfig.from_dict(doc) == RunConfig()
    with pytest.raises(SettingError, match=r"^policy\.width: not a setting"):
        RunConfig.from_dict({**doc, "policy": {"width": 3}})
    with pytest.raises(SettingError, match=r"^algo: expected a mapping"):
        RunConfig.from_dict({**doc, "algo": 3})
    with pytest.raises(SettingError, match=r"^extra: not a setting"):
        RunConfig.from_dict({**doc, "extra": 1})


def test_a_training_fault_is_one_line_with_exit_1(monkeypatch, capsys, tmp_path):
    from loat_graph.a3c.trainer import TrainingStopped
    from loat_graph.cli import train as train_cli

    def stopped(cfg, **kwargs):
        raise TrainingStopped("worker 0: loss is nan at decision 40; last good checkpoint: x")

    monkeypatch.setattr(train_cli, "train", stopped)
    monkeypatch.setattr(sys, "argv", ["loat-train", "experiment=hoz", f"out_dir={tmp_path}"])
    with pytest.raises(SystemExit) as err:
        train_cli.main()
    assert err.value.code == 1
    assert capsys.readouterr().err.strip() == (
        "loat-train: worker 0: loss is nan at decision 40; last good checkpoint: x"
    )
