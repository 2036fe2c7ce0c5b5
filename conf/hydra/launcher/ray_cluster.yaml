# An existing Ray cluster (pip install 'dough-framework[ray]' and the same checkout, or
# the same installed version, on every node; docs/EXPERIMENTS.md, "Launchers"):
#   ray start --head            # on the head node; workers: ray start --address=HEAD:6379
#   RAY_ADDRESS=HEAD:6379 dough run experiment=A hydra/launcher=ray_cluster
# The address is checked first (an unreachable one fails within seconds, one line).
# Each job's folder is packed on its worker and unpacked into the driver's sweep folder,
# so no shared file system is needed (on one, the folders are already there and stay).
# hydra-ray-launcher 1.2.2 passes object_store_memory to ray.init, which Ray refuses
# when connecting to a running cluster: it is set to null here.
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,auto}
    object_store_memory: null
  remote:
    num_cpus: 1
