"""A Ray cluster of several nodes emulated on one machine, and the grid's phases run on it, for
fault-injection runs of the grid (benchmarks/bench_ray.py, benchmarks/scale_grid.py,
tests/test_ray_cluster.py). Nothing else in the package uses this module.

Each node is a real ``ray start --block`` process (its own session, so its own process group)
with its own ``--temp-dir``, ``--num-cpus``, worker-port range and loopback node IP: the head
is 127.0.0.2, the next nodes 127.0.0.3, 127.0.0.4, ... (all of 127.0.0.0/8 is loopback on Linux;
Ray replaces 127.0.0.1 itself by the machine's routable address when clusters are enabled, so the
nodes use the other loopback addresses). Every node runs with ``PYTHONPATH`` set to the
directory that holds this ``agents`` package (:data:`REPO`), so its workers import the same simulator code as the driver.

Faults: :meth:`Node.kill_raylet` sends SIGKILL to that node's raylet (the process found by its
``--temp-dir``) and, at the same moment, to the raylet's descendants (its workers): what a crashed
machine looks like to the rest of the cluster. (Killed alone, the raylet leaves its workers
running for up to a second, until they notice; a worker then finishes the shard it computes and
hands it to the driver, so the lost node fails no task at all.) ``ray stop`` would stop every
node on the machine (and other users' Ray), so it is never used here. :meth:`Node.stop` ends a
node's own process group, by its id.

Only processes started here are signalled, and only by their ids.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.grid.spec import GridSpec

REPO = Path(__file__).resolve().parents[2]
"""The directory that holds the ``agents`` package (a checkout's root): the nodes' ``PYTHONPATH``
and the drivers' working directory."""
HEAD_IP = "127.0.0.2"
OBJECT_STORE_BYTES = 200 * 1024**2
"""Object store per emulated node (a 1,024-run shard's table is about 150 kB)."""


def ray_executable() -> str:
    """The ``ray`` command of this interpreter's environment."""
    exe = Path(sys.executable).with_name("ray")
    if exe.exists():
        return str(exe)
    found = shutil.which("ray")
    if found is None:
        raise RuntimeError("the ray command is not installed (pip install '.[ray]')")
    return found


def free_port(host: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "X"


def _descendants(pid: int) -> list[int]:
    """The pids of every living descendant of ``pid`` (children first found, by /proc's ppid)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int(Path(f"/proc/{entry.name}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


class Node:
    """One emulated node: a ``ray start --block`` process group."""

    def __init__(self, name: str, ip: str, temp_dir: Path, args: list[str], env: dict[str, str]):
        self.name, self.ip, self.temp_dir = name, ip, temp_dir
        self.dead = False
        self._raylet: int | None = None
        self.log_path = temp_dir.parent / f"{name}.log"
        self.cmd = [ray_executable(), "start", "--block", f"--node-ip-address={ip}", f"--temp-dir={temp_dir}",
                    "--disable-usage-stats", *args]
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen(self.cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True)

    def started(self) -> bool:
        """``ray start`` has started this node's processes (its log says it now blocks)."""
        try:
            return "will now block" in self.log_path.read_text(errors="replace")
        except OSError:
            return False

    @property
    def pgid(self) -> int:
        return self.proc.pid  # start_new_session: the group of the ray start process

    def raylet_pid(self, timeout_s: float = 60.0) -> int:
        """The pid of this node's raylet (found by its --temp-dir)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for entry in Path("/proc").iterdir():
                if not entry.name.isdigit():
                    continue
                cmd = _cmdline(int(entry.name))
                if cmd and cmd[0].endswith("/raylet") and any(str(self.temp_dir) in a for a in cmd) \
                        and _state(int(entry.name)) not in ("Z", "X"):
                    return int(entry.name)
            time.sleep(0.2)
        raise RuntimeError(f"no raylet of node {self.name} found (log: {self.log_path})")

    def running(self, task: str) -> bool:
        """Whether a worker of this node runs a task of the function ``task`` now (Ray titles a
        busy worker process ``ray::<function>``, an idle one ``ray::IDLE``)."""
        if self.dead:
            return False
        if self._raylet is None:
            self._raylet = self.raylet_pid()
        return any(_cmdline(d)[:1] == [f"ray::{task}"] for d in _descendants(self._raylet))

    def kill_raylet(self) -> int:
        """SIGKILL this node's raylet and its workers at once (a crashed node); returns the
        raylet's pid."""
        pid = self.raylet_pid()
        for p in [pid, *_descendants(pid)]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, signal.SIGKILL)
        self.dead = True
        return pid

    def stop(self, grace_s: float = 5.0) -> None:
        """End this node: SIGTERM to its process group, SIGKILL after ``grace_s``."""
        self.dead = True
        for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 10.0)):
            try:
                os.killpg(self.pgid, sig)
            except ProcessLookupError:
                return
            try:
                self.proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
            if sig == signal.SIGKILL:
                return
        # the group's other members (raylet, workers, agents) may outlive the ray start process
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pgid, signal.SIGKILL)


class EmulatedCluster:
    """A head node plus worker nodes on loopback addresses, each with ``cpus`` CPUs (the head
    with ``head_cpus``, default ``cpus``; 0 makes a head that only coordinates, as on many real
    clusters).

    Use as a context manager; :attr:`address` is what ``--address`` takes.
    """

    def __init__(self, root: str | Path | None = None, cpus: int = 1, head_cpus: int | None = None):
        self._own_root = root is None
        self.root = Path(tempfile.mkdtemp(prefix="sliprun_ray_")) if root is None else Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.cpus = int(cpus)
        self.head_cpus = self.cpus if head_cpus is None else int(head_cpus)
        self.nodes: list[Node] = []
        self.port = free_port(HEAD_IP)
        self.env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0",
                    "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
        for name in ("RAY_ADDRESS", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"):  # "0" would refuse a second node
            self.env.pop(name, None)

    @property
    def address(self) -> str:
        return f"{HEAD_IP}:{self.port}"

    @staticmethod
    def _ports(k: int) -> list[str]:
        """Node k's share of Ray's default worker-port range 10002-19999 (the nodes share the host)."""
        lo = 10000 + 2000 * k
        return [f"--min-worker-port={lo + 2}", f"--max-worker-port={lo + 1999}"]

    def start_head(self) -> Node:
        args = ["--head", f"--port={self.port}", f"--num-cpus={self.head_cpus}", "--include-dashboard=false",
                f"--object-store-memory={OBJECT_STORE_BYTES}",
                *self._ports(0)]
        node = Node("head", HEAD_IP, self.root / "head", args, self.env)
        self.nodes.append(node)
        self.wait_for_nodes()
        return node

    def add_node(self) -> Node:
        k = len(self.nodes)
        ip = f"127.0.0.{2 + k}"
        args = [f"--address={self.address}", f"--num-cpus={self.cpus}", f"--object-store-memory={OBJECT_STORE_BYTES}",
                *self._ports(k)]
        node = Node(f"node{k}", ip, self.root / f"node{k}", args, self.env)
        self.nodes.append(node)
        self.wait_for_nodes()
        return node

    def alive_ips(self) -> set[str]:
        """IPs of the nodes the cluster counts as alive (asked by a short-lived driver)."""
        code = ("import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False, logging_level='ERROR'); "
                "print(' '.join(n['NodeManagerAddress'] for n in ray.nodes() if n['Alive']))")
        out = subprocess.run([sys.executable, "-c", code, self.address], cwd=REPO, env=self.env, capture_output=True,
                             text=True, timeout=60)
        lines = out.stdout.strip().splitlines()
        return set(lines[-1].split()) if lines else set()

    def wait_for_nodes(self, timeout_s: float = 240.0) -> None:
        """Until every node started here and not stopped is up and counted alive by the cluster
        (a node that exits meanwhile is an error)."""
        deadline = time.monotonic() + timeout_s
        live = [node for node in self.nodes if not node.dead]
        while time.monotonic() < deadline:
            for node in live:
                if node.proc.poll() is not None:
                    raise RuntimeError(f"node {node.name} exited ({node.proc.returncode}); log: {node.log_path}")
            if all(node.started() for node in live):
                try:
                    if {node.ip for node in live} <= self.alive_ips():
                        return
                except subprocess.TimeoutExpired:
                    pass
            time.sleep(1.0)
        raise RuntimeError(f"the Ray nodes {[n.name for n in live]} are not all alive after {timeout_s:.0f} s "
                           f"(logs in {self.root})")

    def stop(self) -> None:
        for node in reversed(self.nodes):
            node.stop()
        self.nodes.clear()
        if self._own_root:
            shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> "EmulatedCluster":
        try:
            self.start_head()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


# --------------------------------------------------------------------------- the grid's phases on it
@dataclass
class Phase:
    """What one phase measured and checked."""

    name: str
    wall_s: float
    runs_per_s: float
    identical: bool
    all_stored: bool
    stored_twice: list[int]
    shards_per_node: dict[str, int] = field(default_factory=dict)
    task_s: float = 0.0
    """Sum of the shards' compute times inside their tasks (log.jsonl wall_s)."""
    task_cpu_s: float = 0.0
    """Sum of the CPU seconds the tasks got (log.jsonl cpu_s): below task_s when the cores were shared."""
    sessions: int = 1
    load_1min: float = 0.0
    notes: list[str] = field(default_factory=list)
    victim_before: int | None = None
    """Node loss: shards the lost node had computed when it was killed."""

    @property
    def ok(self) -> bool:
        return self.identical and self.all_stored and not self.stored_twice


def grid_args(spec: GridSpec, out: Path) -> list[str]:
    four = ["--potential-tactic", spec.options.potential_tactic] if spec.options.potential_tactic != "off" else []
    return ["--participant", spec.participant.name, "--w-step", f"{spec.w_step:g}", "--e-step", f"{spec.e_step:g}",
            "--e-span", f"{spec.e_span:g}", "--duration", f"{spec.duration_s:g}", "--shard-runs", str(spec.shard_runs),
            "--out", str(out), "--no-progress", *four]


def driver(spec: GridSpec, out: Path, address: str | None, env: dict[str, str] | None = None) -> subprocess.Popen:
    """A driver process: the grid command on the local backend (2 workers) or on the cluster."""
    backend = ["--workers", "2"] if address is None else ["--backend", "ray", "--address", address]
    return subprocess.Popen([sys.executable, "-m", "agents.grid", *grid_args(spec, out), *backend], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def finish(proc: subprocess.Popen, what: str, timeout_s: float = 3600.0) -> str:
    out, err = proc.communicate(timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"{what}: exit status {proc.returncode}: {err.strip()[-2000:]}")
    return out


def stored(spec: GridSpec, out: Path) -> int:
    return len(list(spec.root(out).glob("shard-*.parquet")))


def wait_for_shards(spec: GridSpec, out: Path, n: int, proc: subprocess.Popen) -> None:
    while stored(spec, out) < n:
        if proc.poll() is not None:
            raise RuntimeError(f"the driver ended before {n} shards were stored: {proc.communicate()[1][-2000:]}")
        time.sleep(0.05)


def checksums(spec: GridSpec, out: Path) -> dict[str, str]:
    """``{shard file name: SHA-256}`` of the grid's store as it stands: the manifest's table updated
    by the checksum log of a grid still running or interrupted (:meth:`ShardStore.checksums`)."""
    from .stored import grid_store

    store = grid_store(spec, out)
    return {store.name(i): d for i, d in sorted((store.checksums() or {}).items())}


def log_sessions(spec: GridSpec, out: Path) -> list[list[dict[str, Any]]]:
    sessions: dict[str, list[dict[str, Any]]] = {}
    for line in (spec.root(out) / "log.jsonl").read_text().splitlines():
        rec = json.loads(line)
        sessions.setdefault(rec["session"], []).append(rec)
    return list(sessions.values())


def check(spec: GridSpec, out: Path, ref: dict[str, str], name: str, wall_s: float, notes: list[str]) -> Phase:
    sums = checksums(spec, out)
    sessions = log_sessions(spec, out)
    seen: dict[int, int] = {}
    per_node: dict[str, int] = {}
    task_s = cpu_s = 0.0
    for rec in (r for s in sessions for r in s):
        task_s += float(rec.get("wall_s", 0.0))
        cpu_s += float(rec.get("cpu_s", 0.0))
        seen[rec["shard"]] = seen.get(rec["shard"], 0) + 1
        node = rec.get("node", "local")
        per_node[node] = per_node.get(node, 0) + 1
    return Phase(name=name, wall_s=round(wall_s, 2), runs_per_s=round(spec.n_runs / wall_s, 1),
                 identical=sums == ref, all_stored=len(sums) == spec.n_shards == stored(spec, out),
                 stored_twice=sorted(i for i, k in seen.items() if k > 1), shards_per_node=per_node,
                 task_s=round(task_s, 1), task_cpu_s=round(cpu_s, 1),
                 sessions=len(sessions), load_1min=round(os.getloadavg()[0], 2), notes=notes)


def run_phase(spec: GridSpec, out: Path, address: str | None, ref: dict[str, str] | None, name: str) -> Phase:
    t0 = time.perf_counter()
    finish(driver(spec, out, address), name)
    wall = time.perf_counter() - t0
    return check(spec, out, ref if ref is not None else checksums(spec, out), name, wall, [])


def node_loss(spec: GridSpec, out: Path, cluster: EmulatedCluster, victim: Node, ref: dict[str, str],
              at_fraction: float = 0.25) -> Phase:
    """Two nodes; ``victim``'s raylet is SIGKILLed once ``at_fraction`` of the shards is stored
    and ``victim`` has computed at least one of them (so it is busy when it dies)."""
    t0 = time.perf_counter()
    proc = driver(spec, out, cluster.address)
    wait_for_shards(spec, out, max(1, int(at_fraction * spec.n_shards)), proc)
    while not any(r.get("node") == victim.ip for s in log_sessions(spec, out) for r in s):
        if proc.poll() is not None:
            raise RuntimeError(f"the grid ended before {victim.name} computed a shard")
        time.sleep(0.05)
    pid = victim.kill_raylet()
    at_kill = stored(spec, out)
    victim_before = sum(1 for s in log_sessions(spec, out) for r in s if r.get("node") == victim.ip)
    finish(proc, "node loss")
    wall = time.perf_counter() - t0
    phase = check(spec, out, ref, "node lost", wall, [])
    phase.notes.append(f"raylet of {victim.name} ({victim.ip}, pid {pid}) SIGKILLed with {at_kill} of {spec.n_shards} "
                       f"shards stored ({victim_before} of them computed on {victim.name}; "
                       f"{phase.shards_per_node.get(victim.ip, 0)} in the end)")
    phase.victim_before = victim_before
    return phase


def driver_loss(spec: GridSpec, out: Path, cluster: EmulatedCluster, ref: dict[str, str],
                at_fraction: float = 0.4) -> Phase:
    """The driver SIGKILLed once ``at_fraction`` of the shards is stored, then run again."""
    t0 = time.perf_counter()
    proc = driver(spec, out, cluster.address)
    wait_for_shards(spec, out, max(1, int(at_fraction * spec.n_shards)), proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    at_kill = stored(spec, out)
    t1 = time.perf_counter()
    finish(driver(spec, out, cluster.address), "resumed driver")
    wall = time.perf_counter() - t0
    notes = [f"driver (pid {proc.pid}) SIGKILLed with {at_kill} of {spec.n_shards} shards stored; the same command "
             f"then computed the other {spec.n_shards - at_kill} in {time.perf_counter() - t1:.1f} s"]
    return check(spec, out, ref, "driver lost + resumed", wall, notes)
