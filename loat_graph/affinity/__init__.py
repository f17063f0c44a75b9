"""LOAT's affinity modules (Dai et al., LLM-enhanced Object Affinities Transfer) as a plugin for
any object-navigation policy: text embeddings of categories, experiential affinities (eq. 1-2),
generalized affinities from an LLM relevance source (eq. 3), dynamic fusion (eq. 4) and the
activation of semantic maps or graph nodes (eq. 5-7). See docs/affinity.md."""

from loat_graph.affinity.activation import (
    activate_channels,
    activate_nodes,
    node_factor,
    scaled_affinity,
)
from loat_graph.affinity.experiential import ExperientialAffinity, masked_softmax
from loat_graph.affinity.fusion import (
    CONTEXT_DIM,
    CONTEXT_FEATURES,
    AffinityFusion,
    FusedAffinity,
)
from loat_graph.affinity.generalized import generalized_affinity
from loat_graph.affinity.llm_client import (
    ChatCompletionsClient,
    EndpointError,
    EndpointSettings,
    fill_table,
)
from loat_graph.affinity.prompt import MalformedAnswerError, build_messages, parse_answer
from loat_graph.affinity.relevance import (
    EmbeddingFallback,
    RelevanceSource,
    RelevanceTable,
    TableRow,
    TableWithFallback,
    load_relevance_table,
    relevance_matrix,
)
from loat_graph.affinity.text import (
    CachedEncoder,
    SentenceTransformerEncoder,
    TextEncoder,
    build_embedding_cache,
    category_to_words,
)

__all__ = [
    "CONTEXT_DIM",
    "CONTEXT_FEATURES",
    "AffinityFusion",
    "CachedEncoder",
    "ChatCompletionsClient",
    "EmbeddingFallback",
    "EndpointError",
    "EndpointSettings",
    "ExperientialAffinity",
    "FusedAffinity",
    "MalformedAnswerError",
    "RelevanceSource",
    "RelevanceTable",
    "SentenceTransformerEncoder",
    "TableRow",
    "TableWithFallback",
    "TextEncoder",
    "activate_channels",
    "activate_nodes",
    "node_factor",
    "build_embedding_cache",
    "build_messages",
    "category_to_words",
    "fill_table",
    "generalized_affinity",
    "load_relevance_table",
    "masked_softmax",
    "parse_answer",
    "relevance_matrix",
    "scaled_affinity",
]
