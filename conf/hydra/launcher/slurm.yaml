# A SLURM cluster through hydra-submitit-launcher (pip install 'dough-framework[slurm]'),
# one task of one CPU per run; the job folders must be on a shared file system:
#   dough run experiment=A hydra/launcher=slurm hydra.launcher.partition=cpu
# A 300 s simulated run takes well under a minute of CPU; timeout_min leaves margin.
defaults:
  - submitit_slurm

timeout_min: 30
cpus_per_task: 1
tasks_per_node: 1
mem_gb: 4
nodes: 1
array_parallelism: 64
