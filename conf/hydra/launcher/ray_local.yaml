# A Ray instance started on this machine, bound to the loopback interface
# (pip install 'dough-framework[ray]'); its size: +hydra.launcher.ray.init.num_cpus=N.
# For an existing cluster use ray_cluster. `dough run` makes hydra-ray-launcher run
# the jobs through dough_framework.experiments.ray_launcher (job folders come back).
defaults:
  - ray

ray:
  init:
    address: null
    _node_ip_address: 127.0.0.1
    include_dashboard: false
  remote:
    num_cpus: 1
