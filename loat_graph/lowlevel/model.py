"""The low-level actor-critic: detections, target and previous action (and, for HOZ's design, the
sub-goal zone) through an LSTM to one of the six actions."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from loat_graph.batching import stack_batches
from loat_graph.lowlevel.subgoal import N_SUBGOAL_SCALARS
from loat_graph.sim.grid import N_ACTIONS

#: Previous-action index at the first step of an episode (one past the real actions).
NO_ACTION = N_ACTIONS


@dataclass(frozen=True)
class LowLevelInput:
    """Policy inputs of B steps over V categories.

    Attributes:
        detected: (B, V) float multi-hot detections at the current pose.
        target: (B,) long target category.  prev_action: (B,) long (``NO_ACTION`` at the start).
        subgoal: (B, V) float prior features of the sub-goal zone, normalised to sum 1 (zeros
            without a sub-goal), or None (SAVN).
        subgoal_scalars: (B, N_SUBGOAL_SCALARS) float, or None.
    """

    detected: Tensor
    target: Tensor
    prev_action: Tensor
    subgoal: Tensor | None = None
    subgoal_scalars: Tensor | None = None


@dataclass(frozen=True)
class StepOutput:
    """What ``act`` returns."""

    action: Tensor  # (B,) long
    log_prob: Tensor  # (B,)
    entropy: Tensor  # (B,)
    value: Tensor  # (B,)
    hidden: tuple[Tensor, Tensor]  # LSTM (h, c), each (B, H)
    logits: Tensor  # (B, N_ACTIONS)


@dataclass(frozen=True)
class Evaluation:
    """What ``evaluate_sequence`` returns for T steps of one episode ((T,) each, hidden (1, H))
    and ``evaluate_actions`` for T steps of B environments ((T, B) each, hidden (B, H))."""

    log_prob: Tensor  # (T,) or (T, B)
    entropy: Tensor
    value: Tensor
    hidden: tuple[Tensor, Tensor]  # LSTM (h, c) after the last step


def stack_inputs(items: list[LowLevelInput]) -> LowLevelInput:
    """Concatenate the batches of several inputs (e.g. the T steps of a rollout)."""
    return stack_batches(items)


def _log_probs_entropy(logits: Tensor) -> tuple[Tensor, Tensor]:
    log_p = torch.log_softmax(logits, -1)
    return log_p, -(log_p.exp() * log_p).sum(-1)


def _norm_columns_(weight: Tensor, std: float) -> None:
    """SAVN/A3C's actor-critic init: Gaussian rows scaled to norm ``std``."""
    with torch.no_grad():
        weight.normal_()
        weight.mul_(std / weight.pow(2).sum(1, keepdim=True).sqrt())


class LowLevelPolicy(nn.Module):
    r"""SAVN's non-adaptive A3C on detector outputs; with ``subgoal``, HOZ's own low-level design.

    Per step, with :math:`E` (V, D) the text embeddings, :math:`m` (V,) the multi-hot detections
    and :math:`t` the target, the LSTM reads

    .. math::
        x = \mathrm{relu}\big(W\,[\,m,\ \tfrac{m^\top E}{\max(1, |m|)},\ E_t,\ m_t,\
              \mathrm{onehot}(a_{t-1})\,] + b\big)

    i.e. the detections both as a linear layer over the multi-hot and as the mean text embedding
    of the detected categories, the target's embedding, the detector's report on the target and
    the previous action (``NO_ACTION`` first). With ``subgoal`` the bracket also holds the
    sub-goal zone's embedding :math:`f^\top E` (:math:`f` its prior features, normalised to sum
    1) and :data:`N_SUBGOAL_SCALARS` scalars. Then one LSTM layer, a linear actor over the six
    actions (Done included; SAVN's init, std 0.01) and a linear critic.

    Args:
        embeddings: (V, D) text embeddings of the vocabulary (a buffer; saved in checkpoints).
        hidden: LSTM width H. (default 128)
        subgoal: take HOZ's sub-goal zone inputs. (default False)
        embed: width of the input layer W. (default 192)

    Shapes:
        input: :class:`LowLevelInput` of B steps; hidden (h, c) each (B, H).
        output: logits (B, 6), value (B,), hidden (h, c).
    """

    def __init__(
        self, embeddings: Tensor, hidden: int = 128, subgoal: bool = False, embed: int = 192
    ) -> None:
        super().__init__()
        if embeddings.dim() != 2:
            raise ValueError(
                f"LowLevelPolicy: embeddings must be (V, D), got {tuple(embeddings.shape)}"
            )
        v, d = embeddings.shape
        self.hidden_dim, self.subgoal, self.embed_dim = hidden, subgoal, embed
        self.register_buffer("embeddings", embeddings.float())
        n_in = v + 2 * d + 1 + N_ACTIONS + 1 + ((d + N_SUBGOAL_SCALARS) if subgoal else 0)
        # One input layer over everything: per step, every op costs ~10 us of dispatch on CPU.
        self.input_layer = nn.Linear(n_in, embed)
        # One nn.LSTM serves both paths: a fused sequence call for training, its cell per step.
        self.lstm = nn.LSTM(embed, hidden)
        self.heads = nn.Linear(hidden, N_ACTIONS + 1)  # actor logits, then the critic's value
        self.reset_parameters()

    def reset_parameters(self) -> None:
        _norm_columns_(self.heads.weight[:N_ACTIONS], 0.01)
        _norm_columns_(self.heads.weight[N_ACTIONS:], 1.0)
        nn.init.zeros_(self.heads.bias)
        nn.init.zeros_(self.lstm.bias_ih_l0)
        nn.init.zeros_(self.lstm.bias_hh_l0)

    @property
    def vocab_size(self) -> int:
        return int(self.embeddings.shape[0])

    def initial_hidden(self, batch: int = 1) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.hidden_dim, device=self.embeddings.device)
        return z, z.clone()

    def encode(self, x: LowLevelInput) -> Tensor:
        """The LSTM's input (B, embed) for B independent steps."""
        m = x.detected  # (B, V)
        if m.shape[-1] != self.vocab_size:
            raise ValueError(
                f"LowLevelPolicy: detections over {m.shape[-1]} categories, the model "
                f"was built for {self.vocab_size}; use the same vocabulary"
            )
        mean_emb = (m @ self.embeddings) / m.sum(-1, keepdim=True).clamp(min=1.0)  # (B, D)
        parts = [
            m,
            mean_emb,
            self.embeddings[x.target],
            m.gather(1, x.target[:, None]),  # (B, 1) the detector's report on the target
            F.one_hot(x.prev_action, N_ACTIONS + 1).to(m.dtype),
        ]
        if self.subgoal:
            if x.subgoal is None or x.subgoal_scalars is None:
                raise ValueError(
                    "LowLevelPolicy(subgoal=True) needs subgoal inputs; build them "
                    "with a SubgoalPlanners (loat_graph.lowlevel.subgoal)"
                )
            parts += [x.subgoal @ self.embeddings, x.subgoal_scalars]  # (B, D), (B, S)
        return F.relu(self.input_layer(torch.cat(parts, -1)))

    def _heads(self, h: Tensor) -> tuple[Tensor, Tensor]:
        out = self.heads(h)  # (B, 7)
        return out[:, :N_ACTIONS], out[:, N_ACTIONS]

    def forward(
        self,
        x: LowLevelInput,
        hidden: tuple[Tensor, Tensor],
    ) -> tuple[Tensor, Tensor, tuple[Tensor, Tensor]]:
        """One step of B agents: logits (B, 6), value (B,), the new (h, c)."""
        h, c = torch.lstm_cell(self.encode(x), hidden, *self.lstm.all_weights[0])  # (B, H) each
        logits, value = self._heads(h)
        return logits, value, (h, c)

    def act(
        self,
        x: LowLevelInput,
        hidden: tuple[Tensor, Tensor],
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> StepOutput:
        """Sample (or, ``deterministic``, take the argmax of) an action."""
        logits, value, hidden = self(x, hidden)
        log_p, entropy = _log_probs_entropy(logits)  # (B, 6), (B,)
        if deterministic:
            action = logits.argmax(-1)
        else:  # inverse-CDF sampling: a third of torch.multinomial's cost at batch 1
            u = torch.rand(logits.shape[0], 1, generator=generator)
            action = (log_p.exp().cumsum(-1) < u).sum(-1).clamp(max=N_ACTIONS - 1)
        return StepOutput(
            action, log_p.gather(1, action[:, None])[:, 0], entropy, value, hidden, logits
        )

    def get_value(self, x: LowLevelInput, hidden: tuple[Tensor, Tensor]) -> Tensor:
        return self(x, hidden)[1]

    def evaluate_sequence(
        self, xs: LowLevelInput, hidden: tuple[Tensor, Tensor], actions: Tensor
    ) -> Evaluation:
        """Log-probabilities, entropies and values of T consecutive steps of one episode from
        the LSTM state ``hidden`` (each (1, H)) before the first: the same numbers as T calls
        of ``act``, in one sequence pass (what the A3C loss back-propagates through).

        Shapes: xs with batch T, actions (T,) -> (T,) each.
        """
        z = self.encode(xs)[:, None]  # (T, 1, embed)
        out, (h, c) = self.lstm(z, (hidden[0][None], hidden[1][None]))  # (T, 1, H)
        logits, value = self._heads(out[:, 0])
        log_p, entropy = _log_probs_entropy(logits)
        return Evaluation(log_p.gather(1, actions[:, None])[:, 0], entropy, value, (h[0], c[0]))

    def evaluate_actions(
        self,
        obs: list[LowLevelInput] | LowLevelInput,
        actions: Tensor,
        hidden: tuple[Tensor, Tensor],
        episode_start: Tensor,
    ) -> Evaluation:
        """Re-run the policy over T steps of B environments (the synchronous trainer's loss; the
        signature of ``ZonePolicy.evaluate_actions``): the input layer and the heads run once
        over all T x B steps, the LSTM cell steps through time, its state reset inline where an
        episode starts (``state * (1 - start)``). The same numbers as T calls of ``act``.

        Shapes: obs: T inputs of batch B (or one of T * B, time-major); actions, episode_start
        (T, B); hidden (B, H) each -> log_prob, entropy, value (T, B); hidden after the last step
        (B, H) each.
        """
        n_t, b = actions.shape
        flat = stack_inputs(obs) if isinstance(obs, list) else obs  # T * B, time-major
        z = self.encode(flat).view(n_t, b, -1)  # (T, B, embed), time-major
        h, c = hidden
        weights = self.lstm.all_weights[0]
        hs = []
        for t in range(n_t):
            keep = (1.0 - episode_start[t].to(h.dtype))[:, None]
            h, c = torch.lstm_cell(z[t], (h * keep, c * keep), *weights)
            hs.append(h)
        logits, value = self._heads(torch.cat(hs))  # (T * B, 6), (T * B,)
        log_p, entropy = _log_probs_entropy(logits)
        lp = log_p.gather(1, actions.reshape(-1, 1))[:, 0]
        return Evaluation(lp.view(n_t, b), entropy.view(n_t, b), value.view(n_t, b), (h, c))
