# A3C (loat_graph.a3c.config.A3CConfig); defaults are HOZ's.
name: a3c
lr: 1.0e-4
gamma: 0.99
tau: 1.0
entropy_coef: 0.01
value_coef: 0.5
max_grad_norm: 100.0
rollout: 10              # decisions per update, on each of the worker's episodes
envs_per_worker: 4       # episodes a worker steps in lockstep (batched policy calls); 1 = HOZ
workers: 2
backend: local           # single | local (torch.multiprocessing) | ray
ray_address: null        # null: start a local Ray; "auto" or host:port: join a cluster
total_decisions: 60000
max_minutes: null
max_worker_restarts: 3
