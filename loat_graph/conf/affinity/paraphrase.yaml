# The paper's text model; needs its embedding cache, built where a model hub is reachable:
#   python scripts/make_relevance_table.py --embeddings --model paraphrase-MiniLM-L6-v2
defaults:
  - loat
  - _self_
encoder:
  model_name: paraphrase-MiniLM-L6-v2
