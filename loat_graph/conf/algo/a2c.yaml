# A2C: synchronous, batched (loat_graph.a3c.config.A2CConfig). Each of `workers` processes steps
# `envs_per_worker` zone episodes in lockstep (VecZoneEnv); gradients are averaged across them.
name: a2c
lr: 3.0e-4
gamma: 0.99              # per low-level action; a decision of k actions is discounted by gamma^k
tau: 0.95                # GAE lambda
entropy_coef: 0.01
value_coef: 0.5
max_grad_norm: 0.5
rollout: 8               # decisions per update on each episode
envs_per_worker: 128     # N episodes per worker, one batched policy forward per decision
workers: 2
backend: local           # single (in the main process) | local (torch.distributed, gloo)
normalize_advantages: false
total_decisions: 2000000
max_minutes: null
max_worker_restarts: 0
