"""The zone-subgoal actor-critic: a GNN over the zone graph, an LSTM across decisions, and LOAT's
affinity modules as a plugin (``affinity``: ``none`` = HOZ, ``ea``, ``ga``, ``loat``)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch_geometric.nn import DenseGCNConv

from loat_graph.affinity import (
    AffinityFusion,
    ExperientialAffinity,
    generalized_affinity,
    node_factor,
)
from loat_graph.batching import batch_rows, split_rows, stack_batches

AFFINITY_MODES = ("none", "ea", "ga", "loat")
#: Per-zone scalar inputs besides the embedding: agent in zone, visited, anchor distance,
#: the prior's frequency of the target, the online frequency of the target.
N_SCALARS = 5
#: The column of the target prior among the scalars (``ZoneObs.prior_target``).
PRIOR_COLUMN = 3
#: The episode's memory of each zone, read only by a policy built with ``zone_memory``: the
#: share of the zone's cells reached in the episode and the times it was chosen / 5. The
#: batch always carries them after the :data:`N_SCALARS` (``ZoneBatch.scalars``).
N_MEMORY = 2
#: Per-zone features the model derives itself: the affinity-weighted evidence for the target,
#: sum_o f_{k,o} A_F[o] (A_F uniform over the present objects for HOZ), and the number of
#: objects the zone records / 10.
N_DERIVED = 2
#: The layout of the network's parameters; checkpoints of another layout are refused.
LAYOUT = 2
#: c, the actions a zone's search is taken to cost in the rule prior (``rule_prior``): the
#: potential agents' ``search_cost`` (``loat_graph.baselines.potential``), chosen there on val.
RULE_SEARCH_COST = 1000.0
#: The smallest belief the rule prior takes the log of.
RULE_FLOOR = 1e-3


@dataclass(frozen=True)
class ZoneBatch:
    """Policy inputs for B decisions over K zones and V categories.

    Attributes:
        features: (B, K, V) online zone features, frequencies in [0, 1].
        present: (B, V) bool objects in the map.
        scalars: (B, K, N_SCALARS + N_MEMORY).  adjacency: (B, K, K) proximity weights.
        valid: (B, K) bool.  target: (B,) long.  context: (B, 3) fusion context features.
    """

    features: Tensor
    present: Tensor
    scalars: Tensor
    adjacency: Tensor
    valid: Tensor
    target: Tensor
    context: Tensor

    def index(self, i: int | slice) -> ZoneBatch:
        return batch_rows(self, i)

    @staticmethod
    def stack(items: list[ZoneBatch]) -> ZoneBatch:
        return stack_batches(items)


@dataclass(frozen=True)
class PolicyOutput:
    """What ``act`` and ``evaluate_actions`` return."""

    action: Tensor  # (B,) long
    log_prob: Tensor  # (B,)
    entropy: Tensor  # (B,)
    value: Tensor  # (B,)
    hidden: tuple[Tensor, Tensor]  # LSTM (h, c), each (B, H)
    gamma: Tensor  # (B, 1) fusion weight (0 for ea/none, 1 for ga)
    affinity: Tensor  # (B, V) fused affinities (zeros for none)
    logits: Tensor  # (B, K)
    #: (B, K) target-location logits of the auxiliary head (``locate_head``), else None.
    locate: Tensor | None = None


@dataclass(frozen=True)
class _NodeInputs:
    """What :meth:`ZonePolicy._node_inputs` forms of B decisions before A_F is known: the mean
    weights (B, K, V), each zone's 0/1 membership divided by its count, the count (B, K, 1), the
    scalars the trunk reads (B, K, S), and the projected mean embeddings: (B, K, H) ``proj`` for
    the target-blind trunk; otherwise [W E_N] ``proj`` and [P E_N] ``proj_p`` (B, K, H) with the
    target's rows ``tn`` (B, 1, 2H). LOAT's update cuts it into its T steps (``split_rows``)."""

    mean_w: Tensor
    count: Tensor
    scalars: Tensor
    proj: Tensor
    proj_p: Tensor | None
    tn: Tensor | None


def fresh_first_mask(obs: ZoneBatch) -> Tensor:
    """(B, K) bool: the zones the training-free zone agents consider, in tensor form. The valid
    zones not visited yet; once there are none, the valid zones with a cell not reached yet (a
    local search finds news); once there are none, every valid zone. The same sets as
    ``loat_graph.baselines.zone_agents``' ``fresh`` and ``search_fallback`` candidates, read
    from the batch's visited scalar and its coverage (the first :data:`N_MEMORY` scalar)."""
    valid = obs.valid
    fresh = valid & (obs.scalars[..., 1] < 0.5)
    search = valid & (obs.scalars[..., N_SCALARS] < 1.0)
    return torch.where(
        fresh.any(-1, keepdim=True),
        fresh,
        torch.where(search.any(-1, keepdim=True), search, valid),
    )


def searched_belief_score(prior: Tensor, reached: Tensor, anchor_dist: Tensor) -> Tensor:
    r"""The rule prior's log-score of each zone (any shape, element-wise): the log of its belief
    per expected action cost, :math:`\log b_k - \log(1 + 100 d_k / c)`, with :math:`d_k` the
    actions to its anchor / 100 and c :data:`RULE_SEARCH_COST`, the potential agents' score. The
    belief is the zone's target prior :math:`p_k` updated by Bayes' rule on the episode's search
    of it, :math:`b_k = p_k (1 - u_k) / (1 - p_k u_k)`, with :math:`u_k` the share of its cells
    already reached (and not seen from, or the episode would have ended): an unvisited zone
    keeps its prior, a searched one falls towards 0 as its cells run out. Clamped below at
    :data:`RULE_FLOOR`. The one definition of the rule, read by the residual actor
    (:func:`rule_logits`) and by ``agent=potential_searched``."""
    p, u = prior.clamp(0.0, 1.0), reached.clamp(0.0, 1.0)
    belief = p * (1.0 - u) / (1.0 - p * u).clamp_min(1e-6)
    cost = torch.log1p(anchor_dist.clamp_min(0.0) * 100.0 / RULE_SEARCH_COST)
    return torch.log(belief.clamp_min(RULE_FLOOR)) - cost


def rule_logits(obs: ZoneBatch) -> Tensor:
    """(B, K) :func:`searched_belief_score` of the batch's zones: its target prior (the
    ``ZoneObs.prior_target`` scalar), coverage (the first :data:`N_MEMORY` scalar) and anchor
    distance. It reads only the batch (no privileged input)."""
    sc = obs.scalars
    return searched_belief_score(sc[..., PRIOR_COLUMN], sc[..., N_SCALARS], sc[..., 2])


def relative_prior(scalars: Tensor) -> Tensor:
    """(B, K, S) scalars with the target prior (column :data:`PRIOR_COLUMN`) divided by its
    maximum over the decision's zones (0 where every zone's prior is 0; padded zones carry 0):
    the zones' prior relative to the best one, unchanged when the prior of every zone is scaled
    by the same factor, as the potential rules' ranking is (``model.prior_relative``)."""
    p = scalars[..., PRIOR_COLUMN]  # (B, K)
    top = p.amax(-1, keepdim=True)  # (B, 1)
    rel = torch.where(top > 0, p / top.clamp_min(1e-12), torch.zeros_like(p))
    return torch.cat(
        [scalars[..., :PRIOR_COLUMN], rel[..., None], scalars[..., PRIOR_COLUMN + 1 :]], -1
    )


def gcn_adjacency(adjacency: Tensor) -> Tensor:
    r"""(B, K, K) the normalised adjacency :math:`D^{-1/2} (A + I) D^{-1/2}` that PyG's
    ``DenseGCNConv`` forms from (B, K, K) edge weights :math:`A` (the diagonal set to 1, the
    degrees clamped below at 1), formed once for all the GNN's layers instead of once in each."""
    k = adjacency.shape[-1]
    adj = adjacency.clone()
    idx = torch.arange(k, device=adj.device)
    adj[..., idx, idx] = 1.0
    d = adj.sum(-1).clamp(min=1).pow(-0.5)  # (B, K)
    return d[..., :, None] * adj * d[..., None, :]


def _log_probs_entropy(logits: Tensor, valid: Tensor) -> tuple[Tensor, Tensor]:
    """Log-probabilities (B, K) over valid zones and the entropy (B,) (invalid zones: p = 0)."""
    log_p = torch.log_softmax(logits, -1)
    # Zero the -inf entries before multiplying: torch.where would still back-propagate the
    # NaN of 0 * -inf from the unselected branch.
    safe = log_p.masked_fill(~valid, 0.0)
    return log_p, -(safe.exp() * safe).masked_fill(~valid, 0.0).sum(-1)


class ZonePolicy(nn.Module):
    r"""GNN + LSTM actor-critic that scores every zone of the current scene graph.

    Node input of zone :math:`m`: its embedding :math:`E_N[m]`, the mean text embedding of the
    categories it records, activated by LOAT (eq. 7, :func:`activate_nodes`) with
    :math:`A_F = \gamma A_G + (1-\gamma) A_E`, conditioned on the target's embedding :math:`t`
    before the GNN: :math:`x_m = \mathrm{ReLU}(W E_N'[m] + W_t t + (P E_N'[m]) \odot (Q t) + W_s s_m)`
    (a factorised bilinear term lets a node score its objects against the target), with
    :data:`N_SCALARS` scalars and :data:`N_DERIVED` derived ones :math:`s_m` (the zone's
    affinity-weighted evidence for the target). Two dense GCN layers (PyG ``DenseGCNConv``, edge weights = HOZ proximity) give node
    states x (B, K, H); their mean and max over the valid zones and the target feed an LSTM cell
    across decisions; the actor scores each node state joined with the LSTM state (invalid zones
    masked), the critic reads the LSTM state with the mean and max of the node states.

    HOZ, E.A., G.A. and LOAT share this trunk; they differ only in :math:`A_F` (uniform for
    HOZ), so the ablations stay comparable.

    Args:
        embeddings: (V, D) text embeddings of the vocabulary (a buffer; saved in checkpoints).
        relevance: (V, V) binary relevance S[target, object] (a buffer).
        affinity: ``none`` (HOZ), ``ea``, ``ga`` or ``loat``.
        hidden: width H of node states and the LSTM. (default 64)
        key_dim: size of E.A.'s queries and keys. (default 64)
        zone_memory: also read the :data:`N_MEMORY` memory scalars of each zone (off: the
            released checkpoints' inputs).
        locate_head: a linear head on the node states x (B, K, H) giving each zone's logit of
            "some pose of this zone sees the target", trained by the trainer's auxiliary loss
            (``algo.aux_coef``) on the training scenes' ground truth; the actor and critic do not
            read it, so it shapes the node states only through their shared gradient.
        fresh_first: the actor chooses among the zones the training-free rules would consider
            (:func:`fresh_first_mask`: unvisited zones first, then zones with cells left to
            search), so it learns their order, not whether to go back (off: every valid zone).
        rule_prior: beta >= 0; with beta > 0 the actor is a residual on a rule: its logits are
            the learned scores plus beta times :func:`rule_logits` (the target prior, updated on
            the episode's search, per expected action cost), and the actor's last layer starts
            at zero, so the untrained policy's greedy choice is the rule's and training learns
            the correction (residual policy learning, Silver et al. 2018). 0: off.
        target_blind: the trunk does not read the target's text embedding (the node input's
            target rows and the LSTM's target input are those of a zero embedding, their
            biases), so the policy knows the target only through the per-zone scalars (the
            target prior, the target's recorded frequency) and, for E.A., G.A. and LOAT, the
            affinities: a category-agnostic trunk, as the potential rules are (off: HOZ's).
        prior_relative: the trunk reads each zone's target prior divided by the decision's
            largest (:func:`relative_prior`), not its value: what the policy reads of the prior
            does not change when the pose model is more or less confident about a class as a
            whole (e.g. a class it was never fit on), as the potential rules' choice does not
            (off: the value; the actor's rule prior reads the value either way).
    """

    def __init__(
        self,
        embeddings: Tensor,
        relevance: Tensor,
        affinity: str = "loat",
        hidden: int = 64,
        key_dim: int = 64,
        gnn_layers: int = 2,
        zone_memory: bool = False,
        locate_head: bool = False,
        fresh_first: bool = False,
        rule_prior: float = 0.0,
        target_blind: bool = False,
        prior_relative: bool = False,
    ) -> None:
        super().__init__()
        if affinity not in AFFINITY_MODES:
            raise ValueError(
                f"ZonePolicy: unknown affinity {affinity!r}; use one of {AFFINITY_MODES}"
            )
        v, d = embeddings.shape
        if relevance.shape != (v, v):
            raise ValueError(
                f"ZonePolicy: relevance must be ({v}, {v}), got {tuple(relevance.shape)}"
            )
        self.affinity_mode, self.hidden_dim = affinity, hidden
        self.zone_memory = bool(zone_memory)
        self.fresh_first = bool(fresh_first)
        self.target_blind = bool(target_blind)
        self.prior_relative = bool(prior_relative)
        if not rule_prior >= 0.0:
            raise ValueError(f"ZonePolicy: rule_prior={rule_prior} must be >= 0")
        self.rule_prior = float(rule_prior)
        self.n_scalars = N_SCALARS + (N_MEMORY if zone_memory else 0)
        self.register_buffer("embeddings", embeddings.float())
        self.register_buffer("relevance", relevance.float())
        self.experiential = ExperientialAffinity(d, key_dim) if affinity in ("ea", "loat") else None
        fusion_mode = {"ea": "ea", "ga": "ga", "loat": "learned"}.get(affinity)
        self.fusion = AffinityFusion(hidden, hidden, mode=fusion_mode) if fusion_mode else None
        # Node input: W [E_N'; (P E_N') * (Q t); t; scalars] in H, computed on the vocabulary
        # (the mean embedding and eq. 7's scalar factor commute with the linear maps).
        self.embed_in = nn.Linear(d, 2 * hidden, bias=False)  # E_N -> [W E_N, P E_N]
        self.target_nodes = nn.Linear(d, 2 * hidden)  # t -> [W_t t, Q t]
        self.scalars_in = nn.Linear(self.n_scalars + N_DERIVED, hidden)
        self.gnn = nn.ModuleList(DenseGCNConv(hidden, hidden) for _ in range(gnn_layers))
        self.target_in = nn.Linear(d, hidden)
        self.lstm = nn.LSTMCell(3 * hidden, hidden)
        self.actor = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))
        self.critic = nn.Sequential(nn.Linear(3 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))
        self.locate = nn.Linear(hidden, 1) if locate_head else None
        if self.rule_prior > 0:  # the untrained residual is the rule
            nn.init.zeros_(self.actor[-1].weight)
            nn.init.zeros_(self.actor[-1].bias)

    def initial_hidden(self, batch: int = 1) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.hidden_dim, device=self.embeddings.device)
        return z, z.clone()

    def fusion_parameters(self) -> list[nn.Parameter]:
        return [] if self.fusion is None else list(self.fusion.parameters())

    def affinities(self, obs: ZoneBatch, h: Tensor, table: bool = False) -> tuple[Tensor, Tensor]:
        """A_F (B, V) and gamma (B, 1) for the map's present objects (``table``: as in
        :meth:`_affinity_sources`)."""
        return self._fuse(*self._affinity_sources(obs, table), h, obs)

    def _affinity_sources(self, obs: ZoneBatch, table: bool = False) -> tuple[Tensor, Tensor]:
        """A_E and A_G (B, V) of the decisions' targets over the present objects; they do not
        read the LSTM state (zeros where the mode has none). ``table``: E.A.'s scores from the
        vocabulary's V x V table (``ExperientialAffinity.of_vocabulary``), the training
        update's form for its T x N decisions; the same values up to float rounding."""
        zeros = torch.zeros_like(obs.present, dtype=torch.float32)
        if self.affinity_mode == "none":
            return zeros, zeros
        a_e = (
            self.experiential.of_vocabulary(self.embeddings, obs.target, obs.present, table)
            if self.experiential is not None
            else zeros
        )
        return a_e, generalized_affinity(self.relevance[obs.target], obs.present)  # (B, V)

    def _fuse(self, a_e: Tensor, a_g: Tensor, h: Tensor, obs: ZoneBatch) -> tuple[Tensor, Tensor]:
        """A_F = gamma A_G + (1 - gamma) A_E (B, V) and gamma (B, 1); zeros for HOZ."""
        if self.fusion is None:
            return a_e, torch.zeros(a_e.shape[0], 1)
        fused = self.fusion(a_e, a_g, h, obs.context)
        return fused.affinity, fused.gamma

    def _target_rows(self, linear: nn.Linear, target: Tensor) -> Tensor:
        """``linear`` of the targets' embeddings, (B,) -> (B, out). With more decisions than
        categories (training batches) it maps the V vocabulary rows once and gathers, instead of
        mapping B gathered rows; the same values up to float rounding. ``target_blind``: the
        map of a zero embedding, the bias, for every target."""
        if self.target_blind:
            return linear.bias.expand(target.shape[0], -1)
        if target.shape[0] > self.embeddings.shape[0]:
            return linear(self.embeddings)[target]
        return linear(self.embeddings[target])

    def _encode(self, obs: ZoneBatch, h: Tensor, table: bool = False):
        """Node states before the LSTM. Shapes: obs over B decisions, K zones, V categories;
        h (B, H) (read only by LOAT's learned fusion) -> x (B, K, H), the LSTM input (B, 3H),
        the pooled nodes [mean, max] (B, 2H), gamma (B, 1), A_F (B, V). ``table``: as in
        :meth:`_affinity_sources`."""
        a_f, gamma = self.affinities(obs, h, table)
        return (*self._nodes(obs, self._node_inputs(obs), a_f), gamma, a_f)

    def _node_inputs(self, obs: ZoneBatch) -> _NodeInputs:
        """The part of the node input that does not depend on A_F, so not on the LSTM state
        either: the training update forms it once for a rollout's T x N decisions, also for
        LOAT, whose A_F reads the previous state."""
        # A recorded object (f > 0) is present by construction (``ZoneObs.present``). The
        # features are frequencies, f >= 0, so sign(f) is the 0/1 membership: one element-wise
        # operation instead of a comparison and a bool-to-float copy, each several times slower.
        membership = torch.sign(obs.features)  # (B, K, V)
        count = membership.sum(-1, keepdim=True)  # (B, K, 1)
        hd = self.hidden_dim
        # E_N[m] projected: the mean over the zone's objects of the projected embeddings, [W E_N,
        # P E_N]. The constant mean weights are formed first and the vocabulary's projection is
        # split (folded, for the blind trunk) before the (B, K, V) products, so no (B, K, 2H)
        # tensor is divided or sliced under autograd. The division is in place: the 0/1
        # membership is not needed once divided (the node factor reads the mean weights), and a
        # fresh (B, K, V) tensor's allocation costs more than the division.
        mean_w = membership.div_(count.clamp_min(1.0))  # (B, K, V)
        scalars = obs.scalars[..., : self.n_scalars]  # (B, K, 5 or 7)
        if self.prior_relative:
            scalars = relative_prior(scalars)
        vocab = self.embed_in(self.embeddings)  # (V, 2H)
        if self.target_blind:
            # The target rows are the biases [b_W, b_Q] for every decision, so the node input
            # W E_N' + b_W + (P E_N') * b_Q is one projection of the vocabulary,
            # (W + diag(b_Q) P) E_N' + b_W: one (B, K, V) product, not two.
            tb = self.target_nodes.bias  # (2H,)
            proj = mean_w @ (vocab[:, :hd] + vocab[:, hd:] * tb[hd:])  # (B, K, H)
            return _NodeInputs(mean_w, count, scalars, proj, None, None)
        proj_w, proj_p = mean_w @ vocab[:, :hd], mean_w @ vocab[:, hd:]  # (B, K, H) each
        tn = self._target_rows(self.target_nodes, obs.target)[:, None, :]  # (B, 1, 2H)
        return _NodeInputs(mean_w, count, scalars, proj_w, proj_p, tn)

    def _nodes(self, obs: ZoneBatch, parts: _NodeInputs, a_f: Tensor):
        """The node states given A_F (B, V): x (B, K, H), the LSTM input (B, 3H), the pooled
        nodes (B, 2H). ``parts``: :meth:`_node_inputs` of the same decisions."""
        count = parts.count
        factor = None
        if self.affinity_mode != "none":
            # LOAT eq. 7, node-wise activation: E_N'[m] = E_N[m] * mean_{o in m} |P| A_F[o].
            # A zone records only present objects, so its mean weights are 0 off obs.present
            # and sum to 1 over its |O_m| objects: the weighted sum is the mean, and node_factor
            # takes them with a count of 1 (0 for a zone with no object, whose factor is 1).
            nonempty = (count[..., 0] > 0).float()  # (B, K)
            factor = node_factor(parts.mean_w, a_f, obs.present, count=nonempty)[..., None]
            weights = a_f  # (B, V)
        else:
            present = obs.present.float()  # (B, V)
            weights = present / present.sum(-1, keepdim=True).clamp_min(1.0)  # uniform A_F
        # sum_o f_{k,o} A_F[o], as a product and a sum: a (B, K, V) @ (B, V, 1) batched
        # matrix-vector product runs at a quarter of its speed on CPUs.
        evidence = (obs.features * weights[:, None, :]).sum(-1, keepdim=True)  # (B, K, 1)
        derived = torch.cat([parts.scalars, evidence * 10.0, count / 10.0], -1)  # (B, K, 7|9)
        hd = self.hidden_dim
        if self.target_blind:
            proj = parts.proj if factor is None else parts.proj * factor
            tb = self.target_nodes.bias  # (2H,)
            x = torch.relu(proj + tb[:hd] + self.scalars_in(derived))  # (B, K, H)
        else:
            proj_w, proj_p, tn = parts.proj, parts.proj_p, parts.tn
            if factor is not None:
                proj_w, proj_p = proj_w * factor, proj_p * factor
            x = torch.relu(
                proj_w + tn[..., :hd] + proj_p * tn[..., hd:] + self.scalars_in(derived)
            )  # (B, K, H)
        adj = gcn_adjacency(obs.adjacency)  # (B, K, K)
        for conv in self.gnn:
            # conv(x, obs.adjacency) of DenseGCNConv, its adjacency normalised once for every
            # layer: (D^-1/2 (A + I) D^-1/2) (x W) + b, the bias added by the batched product
            # and the ReLU in place on its fresh output (two fewer (B, K, H) tensors).
            x = torch.relu_(torch.baddbmm(conv.bias, adj, conv.lin(x))) + x  # (B, K, H)
        valid = obs.valid[:, :, None]  # (B, K, 1)
        kept = x * valid  # (B, K, H), padded zones 0
        mean = kept.sum(1) / valid.sum(1).clamp_min(1)  # (B, H)
        # The max over the valid zones: x >= 0 (a ReLU plus residual ReLUs), so zeroing the
        # padded zones leaves it unchanged, and saves masking x with -inf (a (B, K, H) copy
        # forward and backward).
        top = kept.amax(1)  # (B, H)
        t = torch.relu(self._target_rows(self.target_in, obs.target))  # (B, H)
        pooled = torch.cat([mean, top], -1)  # (B, 2H)
        return x, torch.cat([pooled, t], -1), pooled

    def _heads(
        self, x: Tensor, h: Tensor, pooled: Tensor, valid: Tensor, obs: ZoneBatch
    ) -> tuple[Tensor, Tensor]:
        """Actor and critic. Shapes: x (B, K, H), h (B, H), pooled (B, 2H), valid (B, K), obs
        over the same B decisions -> logits (B, K) (invalid zones -inf), value (B,)."""
        # actor(cat[x_m, h]) with the first layer's weight split as [W_x, W_h]: W_h h is computed
        # once per decision, not once per zone (the same function as the concatenation).
        first, rest = self.actor[0], self.actor[1:]
        hd = self.hidden_dim
        pre = x @ first.weight[:, :hd].T + (h @ first.weight[:, hd:].T + first.bias)[:, None, :]
        logits = rest(pre).squeeze(-1)  # (B, K)
        if self.rule_prior > 0:
            logits = logits + self.rule_prior * rule_logits(obs)
        logits = logits.masked_fill(~valid, float("-inf"))  # (B, K)
        value = self.critic(torch.cat([h, pooled], -1)).squeeze(-1)  # (B,)
        return logits, value

    def choosable(self, obs: ZoneBatch) -> Tensor:
        """(B, K) bool zones the actor may choose: ``obs.valid``, or with ``fresh_first``
        :func:`fresh_first_mask` of it."""
        return fresh_first_mask(obs) if self.fresh_first else obs.valid

    def _forward(
        self, obs: ZoneBatch, hidden: tuple[Tensor, Tensor], choosable: Tensor | None = None
    ):
        """Shapes: obs over B decisions, K zones, V categories; hidden (B, H) each; choosable
        (B, K), :meth:`choosable` of obs when None -> logits (B, K), value (B,), (h, c) (B, H),
        gamma (B, 1), A_F (B, V), x (B, K, H)."""
        x, lstm_in, pooled, gamma, a_f = self._encode(obs, hidden[0])
        h, c = self.lstm(lstm_in, hidden)  # (B, H)
        if choosable is None:
            choosable = self.choosable(obs)
        logits, value = self._heads(x, h, pooled, choosable, obs)
        return logits, value, (h, c), gamma, a_f, x

    def _locate(self, x: Tensor) -> Tensor | None:
        """Target-location logits (..., K) of node states x (..., K, H); None without the head."""
        return None if self.locate is None else self.locate(x).squeeze(-1)

    def act(
        self,
        obs: ZoneBatch,
        hidden: tuple[Tensor, Tensor],
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> PolicyOutput:
        choosable = self.choosable(obs)  # (B, K)
        logits, value, hidden, gamma, a_f, _ = self._forward(obs, hidden, choosable)
        log_p, entropy = _log_probs_entropy(logits, choosable)
        if deterministic:
            action = logits.argmax(-1)
        else:
            # Inverse-CDF sampling: cheaper than torch.multinomial at batch 1.
            u = torch.rand(log_p.shape[0], 1, generator=generator).clamp_min(
                1e-7
            )  # never pick a p = 0 zone
            cdf = log_p.exp().cumsum(-1)
            action = (cdf < u * cdf[:, -1:]).sum(-1).clamp_max(log_p.shape[-1] - 1)
        return PolicyOutput(
            action,
            log_p.gather(-1, action[:, None]).squeeze(-1),
            entropy,
            value,
            hidden,
            gamma,
            a_f,
            logits,
        )

    def get_value(self, obs: ZoneBatch, hidden: tuple[Tensor, Tensor]) -> Tensor:
        return self._forward(obs, hidden)[1]

    def evaluate_actions(
        self,
        obs: list[ZoneBatch] | ZoneBatch,
        actions: Tensor,
        hidden: tuple[Tensor, Tensor],
        episode_start: Tensor,
    ) -> PolicyOutput:
        """Re-run the policy over a sequence of T decisions of B environments.

        The LSTM state is reset inline where an episode starts: ``state * (1 - start)``. Where
        the node states do not depend on the recurrent state (every affinity mode but LOAT's
        learned fusion, whose gamma reads the previous LSTM state), the encoder and the heads
        run once over all T x B decisions and only the LSTM cell steps through time; for LOAT,
        the node inputs, A_E, A_G and the heads run once and the fusion, the activation, the
        GNN and the LSTM step through time (the same outputs as T calls of ``act`` up to float
        rounding, in fewer, larger operations; E.A.'s scores come from the vocabulary's table,
        ``ExperientialAffinity.of_vocabulary``).

        Shapes: obs: T batches of B, or one of T * B stacked time-major; actions, episode_start
        (T, B) -> fields stacked as (T, B, ...).
        """
        h, c = hidden
        n_t, b = actions.shape
        flat = ZoneBatch.stack(obs) if isinstance(obs, list) else obs  # T * B, time-major
        choosable = self.choosable(flat)  # (T * B, K)
        if self.affinity_mode == "loat":
            # A_F reads the previous LSTM state, so the node states are formed step by step;
            # what does not depend on A_F (the node inputs, A_E, A_G) is formed once for the T
            # x B decisions, and so are the heads.
            # Every T x B tensor is cut into its T steps by torch.split (``split_rows``), whose
            # backward is one concatenation, not a zero-filled T x B gradient per step as
            # slicing gives.
            steps, parts = split_rows(flat, b), split_rows(self._node_inputs(flat), b)
            a_e, a_g = self._affinity_sources(flat, table=True)  # (T * B, V) each
            a_e, a_g = a_e.split(b), a_g.split(b)
            xs, pools, hs, gams, afs = [], [], [], [], []
            for t, ob in enumerate(steps):
                keep = (1.0 - episode_start[t].float())[:, None]
                h, c = h * keep, c * keep
                a_f, gamma = self._fuse(a_e[t], a_g[t], h, ob)
                x_t, lstm_in, pooled_t = self._nodes(ob, parts[t], a_f)
                h, c = self.lstm(lstm_in, (h, c))
                xs.append(x_t), pools.append(pooled_t), hs.append(h)
                gams.append(gamma), afs.append(a_f)
            x, pooled = torch.cat(xs), torch.cat(pools)
            gamma, a_f = torch.cat(gams), torch.cat(afs)
        else:
            zeros = h.new_zeros(n_t * b, h.shape[1])  # the state is not read
            x, lstm_in, pooled, gamma, a_f = self._encode(flat, zeros, table=True)
            lstm_in = lstm_in.view(n_t, b, -1)
            hs = []
            for t in range(n_t):
                keep = (1.0 - episode_start[t].float())[:, None]
                h, c = self.lstm(lstm_in[t], (h * keep, c * keep))
                hs.append(h)
        logits, value = self._heads(x, torch.cat(hs), pooled, choosable, flat)
        lg, val = logits.view(n_t, b, -1), value.view(n_t, b)
        gam, af = gamma.view(n_t, b, -1), a_f.view(n_t, b, -1)
        valid = choosable.view(n_t, b, -1)
        loc = self._locate(x)
        loc = None if loc is None else loc.view(n_t, b, -1)  # (T, B, K)
        log_p, ent = _log_probs_entropy(lg, valid)
        lp = log_p.gather(-1, actions[..., None]).squeeze(-1)
        return PolicyOutput(actions, lp, ent, val, (h, c), gam, af, lg, loc)
