# A Ray instance started on this machine, bound to the loopback interface
# (pip install 'dough-framework[ray]'). For an existing cluster use ray_cluster.
defaults:
  - ray

ray:
  init:
    address: null
    _node_ip_address: 127.0.0.1
    include_dashboard: false
  remote:
    num_cpus: 1
