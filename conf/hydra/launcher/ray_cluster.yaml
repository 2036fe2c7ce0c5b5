# An existing Ray cluster (pip install 'dough-framework[ray]' on every node, the same
# checkout on a shared file system so job folders land in one place):
#   ray start --head            # on the head node; workers: ray start --address=HEAD:6379
#   RAY_ADDRESS=HEAD:6379 dough run experiment=A hydra/launcher=ray_cluster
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
