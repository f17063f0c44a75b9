# Ablation: generalized (LLM) affinities only (gamma fixed at 1).
defaults:
  - loat
  - _self_
fusion:
  mode: ga
