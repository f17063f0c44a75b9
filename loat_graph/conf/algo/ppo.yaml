# PPO over the same batched rollouts (loat_graph.a3c.config.PPOConfig; recurrent, as cleanrl's
# ppo_atari_lstm): `epochs` passes over each rollout in `minibatches` minibatches of episodes.
name: ppo
lr: 3.0e-4
gamma: 0.99
tau: 0.95
entropy_coef: 0.01
value_coef: 0.5
max_grad_norm: 0.5
rollout: 8
envs_per_worker: 128
workers: 2
backend: local
normalize_advantages: true
clip: 0.2
epochs: 4
minibatches: 4
total_decisions: 2000000
max_minutes: null
max_worker_restarts: 0
