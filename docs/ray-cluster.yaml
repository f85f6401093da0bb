# An on-premise Ray cluster for the grid search (docs/GRID.md, "A real cluster"), for Ray's
# cluster launcher. Replace the addresses, user and key; run from the repository root:
#
#   pip install "ray[default]==<the nodes' Ray version>"   # the launcher needs the default extra
#   ray up docs/ray-cluster.yaml         # ssh to every machine: copy this checkout, install, start Ray
#   ray attach docs/ray-cluster.yaml     # a shell on the head; there:
#     ~/sliprun-venv/bin/python -m agents.grid --participant P3 --backend ray --address auto --out ~/grid_out
#   ray rsync-down docs/ray-cluster.yaml ~/grid_out ./grid_out   # the store (only the head writes it)
#   ray down docs/ray-cluster.yaml
#
# Every machine needs: Linux, ssh access for ssh_user with the key, and python3.11 with venv (the
# driver's Python minor version: Ray refuses workers of another Python or Ray version). The
# setup commands below put the same Ray and the same sliprun checkout on every node; a worker
# whose simulator sources differ from the driver's refuses its shard (CodeMismatchError).
# Open between the machines: TCP 6379 (GCS), the node and object manager ports and the worker
# ports 10002-19999 (https://docs.ray.io/en/latest/ray-core/configure.html#ports-configurations).
# tests/test_grid.py checks this file against Ray's cluster schema.

cluster_name: sliprun-grid

provider:
  type: local
  head_ip: 10.0.0.1
  worker_ips: [10.0.0.2, 10.0.0.3]

auth:
  ssh_user: sliprun
  ssh_private_key: ~/.ssh/id_ed25519

# on-premise: every listed worker is started, none added or removed
min_workers: 2
max_workers: 2
idle_timeout_minutes: 5

# this checkout, copied to every node (the store and caches stay out)
file_mounts:
  ~/sliprun: .
rsync_exclude:
  - "**/.git"
  - "**/grid_out"
  - "**/__pycache__"

setup_commands:
  - python3.11 -m venv ~/sliprun-venv
  # CPU torch first (a bare torch pulls a CUDA build), then the same Ray as the driver
  - ~/sliprun-venv/bin/pip install torch==2.13.0
  - ~/sliprun-venv/bin/pip install -e "$HOME/sliprun[ray]" "ray[default]==2.61.0"

# 1 CPU per shard task; --num-cpus defaults to all cores (the head computes too: give it
# --num-cpus=0 to keep it for the driver alone)
head_start_ray_commands:
  - ~/sliprun-venv/bin/ray stop
  - ulimit -n 65536; ~/sliprun-venv/bin/ray start --head --port=6379 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats
worker_start_ray_commands:
  - ~/sliprun-venv/bin/ray stop
  - ulimit -n 65536; ~/sliprun-venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
