"""Building a ``ZonePolicy`` from typed settings: text embeddings and the relevance matrix."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from loat_graph.affinity import (
    CachedEncoder,
    EmbeddingFallback,
    TableWithFallback,
    load_relevance_table,
    relevance_matrix,
)
from loat_graph.policy.model import AFFINITY_MODES, ZonePolicy
from loat_graph.scenes import vocabulary
from loat_graph.validation import at_least, between, check_fields, non_empty


@dataclass(frozen=True)
class PolicyConfig:
    """The policy's schema (``conf/model``).

    Args:
        affinity: ``none`` (HOZ), ``ea``, ``ga`` or ``loat``.
        hidden: node-state and LSTM width.
        key_dim: E.A. query/key size.
        gnn_layers: dense GCN layers.
        text_model: sentence-transformers model of the embeddings (the cache must match).
        relevance_table: path of the relevance table (None: the shipped one).
        fallback_threshold: cosine similarity above which the embedding fallback says relevant.
        zone_memory: feed the policy each zone's share of cells reached and times chosen in the
            episode (``loat_graph.policy.model.N_MEMORY``; off in the released checkpoints).
        locate_head: add a per-zone target-location head on the node states, trained only by
            ``algo.aux_coef`` (an auxiliary loss; it does not change how the policy acts).
        fresh_first: the actor chooses only among the zones the training-free rules consider
            (unvisited first, then zones with cells left to search;
            ``loat_graph.policy.model.fresh_first_mask``; off in the released checkpoints).
        rule_prior: beta of the residual actor on the rule prior
            (``loat_graph.policy.model.rule_logits``; 0, the default and the released
            checkpoints': no rule term).
        target_blind: the trunk does not read the target's text embedding, only the per-zone
            target scalars and the affinities (``loat_graph.policy.model.ZonePolicy``; off in
            the released checkpoints).
        prior_relative: the trunk reads each zone's target prior relative to the decision's
            largest (``loat_graph.policy.model.relative_prior``; off in the released
            checkpoints).
    """

    affinity: str = "none"
    hidden: int = 64
    key_dim: int = 64
    gnn_layers: int = 2
    text_model: str = "all-MiniLM-L6-v2"
    relevance_table: str | None = None
    fallback_threshold: float = 0.5
    zone_memory: bool = False
    locate_head: bool = False
    fresh_first: bool = False
    rule_prior: float = 0.0
    target_blind: bool = False
    prior_relative: bool = False

    def __post_init__(self) -> None:
        check_fields(
            self,
            "model.",
            {
                "hidden": at_least(1),
                "key_dim": at_least(1),
                "gnn_layers": at_least(0),
                "text_model": non_empty,
                "relevance_table": non_empty,
                "fallback_threshold": between(-1, 1),
                "rule_prior": at_least(0),
            },
        )
        if self.affinity not in AFFINITY_MODES:
            raise ValueError(f"model.affinity={self.affinity!r}: expected one of {AFFINITY_MODES}")


def build_policy(cfg: PolicyConfig, vocab: tuple[str, ...] | None = None) -> ZonePolicy:
    vocab = vocab or vocabulary()
    encoder = CachedEncoder(cfg.text_model)
    emb = torch.from_numpy(encoder.embed(list(vocab)))
    source = TableWithFallback(
        load_relevance_table(cfg.relevance_table),
        EmbeddingFallback(encoder, cfg.fallback_threshold),
        known=vocab,
    )
    rel = torch.from_numpy(relevance_matrix(source, vocab, vocab))
    return ZonePolicy(
        emb,
        rel,
        affinity=cfg.affinity,
        hidden=cfg.hidden,
        key_dim=cfg.key_dim,
        gnn_layers=cfg.gnn_layers,
        zone_memory=cfg.zone_memory,
        locate_head=cfg.locate_head,
        fresh_first=cfg.fresh_first,
        rule_prior=cfg.rule_prior,
        target_blind=cfg.target_blind,
        prior_relative=cfg.prior_relative,
    )
