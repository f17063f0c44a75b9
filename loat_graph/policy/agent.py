"""Zone-level agents for ``loat-eval``: a trained policy, and the training-free zone baselines."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import torch

from loat_graph.policy.graphs import SceneGraphs
from loat_graph.policy.inputs import zone_batch
from loat_graph.policy.model import ZonePolicy
from loat_graph.policy.zone_env import ZoneNavEnv, ZoneObs
from loat_graph.sim.detector_confirm import Reperception
from loat_graph.sim.env import GridNavEnv


class ZoneAgent(ABC):
    """Drives a ``ZoneNavEnv`` decision by decision; subclasses choose the zone."""

    #: Re-perception settings of the zone environment (default off); settable on any zone agent.
    reperception: Reperception = Reperception()
    #: Where a walk to a zone ends (``loat_graph.policy.walks.WALK_GOALS``; default its
    #: anchor); settable on any zone agent (``loat-eval walk_goal=``).
    walk_goal: str = "anchor"

    def __init__(
        self,
        graphs: SceneGraphs | None = None,
        look_around: bool = False,
        reperception: Reperception | None = None,
    ) -> None:
        self.graphs = graphs or SceneGraphs()
        self.look_around = look_around
        if reperception is not None:
            self.reperception = reperception
        self.trace: list[dict] = []
        self.info: dict = {}  # what ``choose`` wants recorded with its decision

    def begin(self, env: ZoneNavEnv, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    @abstractmethod
    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        """The zone to walk to (or to search, when the agent is already at its anchor)."""

    def run_episode(self, env: GridNavEnv, seed: int) -> None:
        """Run one episode; ``self.trace`` then holds one dict per decision: ``zone``, ``steps``,
        ``pose`` (after it), ``path`` (pose ids from the decision's start, one per low-level
        action, Done included), ``actions``, and whatever ``choose`` put in ``self.info``."""
        scene = env.world.scene.name
        graph, prior = self.graphs.get(scene)
        walks = (
            None if self.walk_goal == "anchor" else self.graphs.scene_walks(scene, self.walk_goal)
        )
        zenv = ZoneNavEnv(
            graph,
            prior,
            look_around=self.look_around,
            reperception=self.reperception,
            walks=walks,
        )
        walk = _PathRecorder(env)
        obs = zenv.reset(walk)  # type: ignore[arg-type]  # a GridNavEnv in all but name
        self.begin(zenv, seed)
        self.trace = []
        while obs is not None:
            self.info = {}
            first = len(walk.actions)
            zone = self.choose(obs, zenv)
            obs, res = zenv.step(zone)
            self.trace.append(
                {
                    "zone": zone,
                    "steps": res.steps,
                    "pose": env.pose_id,
                    "path": walk.poses[first:],
                    "actions": walk.actions[first:],
                    **self.info,
                }
            )


class _PathRecorder:
    """Forwards everything to a ``GridNavEnv`` and records the pose after each low-level action
    (the zone env and its controllers step only through ``step_raw``)."""

    def __init__(self, env: GridNavEnv) -> None:
        self._env = env
        self.poses: list[int] = [env.pose_id]
        self.actions: list[int] = []

    def __getattr__(self, name: str):  # noqa: ANN204 - whatever the env has
        return getattr(self._env, name)

    def step_raw(self, action: int):  # noqa: ANN201 - StepResult
        res = self._env.step_raw(action)
        self.actions.append(int(action))
        self.poses.append(res.pose_id)
        return res


class PolicyAgent(ZoneAgent):
    """A trained ``ZonePolicy``: greedy (argmax) by default, as HOZ's evaluation."""

    def __init__(
        self,
        policy: ZonePolicy,
        graphs: SceneGraphs | None = None,
        deterministic: bool = True,
        look_around: bool = False,
        reperception: Reperception | None = None,
    ) -> None:
        super().__init__(graphs, look_around, reperception)
        self.policy = policy.eval()
        self.deterministic = deterministic

    def begin(self, env: ZoneNavEnv, seed: int) -> None:
        self.hidden = self.policy.initial_hidden(1)
        torch.manual_seed(seed)
        self.gammas: list[float] = []

    @torch.no_grad()
    def choose(self, obs: ZoneObs, env: ZoneNavEnv) -> int:
        out = self.policy.act(zone_batch(obs, env.graph), self.hidden, self.deterministic)
        self.hidden = out.hidden
        self.gammas.append(float(out.gamma[0, 0]))
        self.info = {
            "gamma": self.gammas[-1],
            "affinity": out.affinity[0].numpy().copy(),
            "present": obs.present.copy(),
            "logits": out.logits[0].numpy().copy(),
        }
        return int(out.action[0])
