# Ablation: experiential affinities only (gamma fixed at 0).
defaults:
  - loat
  - _self_
fusion:
  mode: ea
