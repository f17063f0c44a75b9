# LOAT's affinity modules (docs/affinity.md): components built with hydra.utils.instantiate.
# The policy completes the partial ones: experiential(embed_dim=encoder.dim),
# fusion(state_dim=<LSTM size>). fusion.mode: learned | ea (gamma = 0) | ga (gamma = 1).
encoder:
  _target_: loat_graph.affinity.CachedEncoder
  model_name: all-MiniLM-L6-v2
  path: null
relevance:
  _target_: loat_graph.affinity.TableWithFallback
  table:
    _target_: loat_graph.affinity.load_relevance_table
    path: null  # default: data/relevance/ithor-relevance-v1.json
  fallback:
    _target_: loat_graph.affinity.EmbeddingFallback
    encoder: ${...encoder}
    threshold: 0.5
experiential:
  _target_: loat_graph.affinity.ExperientialAffinity
  _partial_: true
  key_dim: 64
fusion:
  _target_: loat_graph.affinity.AffinityFusion
  _partial_: true
  hidden_dim: 64
  mode: learned
