"""Training-free zone-level baselines (random, nearest unvisited, LLM-greedy, an oracle) and the
share of episodes the zone-level environment cannot solve."""

from loat_graph.baselines.lookahead import Outcome, ZoneState, simulate_decision, valid_zones
from loat_graph.baselines.zone_agents import (
    LLMGreedyAgent,
    NearestUnvisitedAgent,
    OracleZoneAgent,
    RandomZoneAgent,
    llm_relevance,
    search_fallback,
    searchable,
    zone_relevance_scores,
)

__all__ = [
    "LLMGreedyAgent",
    "NearestUnvisitedAgent",
    "OracleZoneAgent",
    "Outcome",
    "RandomZoneAgent",
    "ZoneState",
    "llm_relevance",
    "search_fallback",
    "searchable",
    "simulate_decision",
    "valid_zones",
    "zone_relevance_scores",
]
