"""The experiments: what measures the product rather than being it.

| package | what | command |
|---|---|---|
| report | the paper's experiments over seeds, into a replication report | `bipedq report` |
| sweep | grids of training runs, locally or on Ray, resumable | `bipedq sweep` |
| benchmarks | speed and size figures | `bipedq bench`, `make bench` |
| sim_transfer | sim2d against sim3d: the same tables and gaits on both | `bipedq transfer` |

They build on the product (bipedq.training, bipedq.evaluate, bipedq.hil); nothing of the
product imports them.
"""
