"""One study over several processes (hosts) on JAX's distributed runtime.

Every process runs the same command. :func:`initialize` joins them: from SLURM or Open MPI
(detected by JAX), from ``JAX_COORDINATOR_ADDRESS``, ``JAX_NUM_PROCESSES`` and
``JAX_PROCESS_ID``, or from explicit values. From then on
:func:`aligncore.studies.montecarlo.simulate` gives each process an equal share of the runs, which
it runs on its own devices (the one-device chunk program on each), and, after each chunk, hands
the statistics blocks that finished anywhere to every process (:func:`exchange_blocks`): each process returns the single-process
result bit for bit, and only process 0 writes files.

Failures end in bounded time: a study that cannot be joined within ``timeout_s`` ends the
process with exit status 2 and a message (JAX's runtime would abort it); a process that dies
mid-study makes the others raise :class:`ProcessLost` at their next exchange (at once when its
sockets close, else when its heartbeats stop for ``timeout_s``).
"""

import hashlib
import json
import math
import os
import socket
import sys
import threading
from typing import NamedTuple

import numpy as np

from .._base import validate
from .statistics import BLOCK, BlockPartial

#: Seconds to wait for every process to join, and without a heartbeat before a process counts as dead.
DEFAULT_TIMEOUT_S = 60.0
#: Environment variables read when no explicit value is given (JAX itself reads only the first).
ENV_COORDINATOR, ENV_NUM_PROCESSES, ENV_PROCESS_ID = "JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"
#: Exit status of a process that gave up joining a study.
JOIN_FAILED = 2


class ProcessLost(RuntimeError):
    """Another process of the study stopped answering (it died, or its host went away)."""


class Cluster(NamedTuple):
    """How this process joins a study: ``coordinator`` "HOST:PORT", ``num_processes``, ``process_id``.

    A field left None is detected by JAX (SLURM, Open MPI).
    """

    coordinator: str | None = None
    num_processes: int | None = None
    process_id: int | None = None


def _whole(field, value, lo):
    try:
        v = int(str(value).strip())
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a whole number, got {value!r}") from None
    if v < lo or isinstance(value, bool) or (isinstance(value, float) and value != v):
        raise ValueError(f"{field}: must be a whole number >= {lo}, got {value!r}")
    return v


def coordinator_address(field, text) -> str:
    """``text`` if it is ``HOST:PORT`` with a port in 1..65535, else ValueError naming ``field``."""
    host, sep, port = str(text).strip().rpartition(":")
    if not sep or not host:
        raise ValueError(f"{field}: expected HOST:PORT, got {text!r}")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"{field}: the port must be a whole number in 1..65535, got {text!r}")
    return f"{host}:{int(port)}"


def cluster(coordinator=None, num_processes=None, process_id=None, environ=None) -> Cluster:
    """The validated :class:`Cluster` of explicit values, else of the environment.

    Explicit values must come as all three. Without them ``JAX_COORDINATOR_ADDRESS``,
    ``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID`` are read; what is still missing is left to JAX's
    detection (SLURM, Open MPI). A process id must satisfy 0 <= id < processes.

    Example:
        >>> cluster("10.0.0.1:1234", 2, 2)
        Traceback (most recent call last):
        ValueError: process-id: must satisfy 0 <= process-id < num-processes (2), got 2
    """
    env = os.environ if environ is None else environ
    given = {"coordinator": coordinator, "num-processes": num_processes, "process-id": process_id}
    if any(v is not None for v in given.values()):
        missing = [k for k, v in given.items() if v is None]
        if missing:
            raise ValueError(
                f"{missing[0]}: give --coordinator, --num-processes and --process-id together (or none of "
                f"them: the environment), got only {', '.join(k for k in given if k not in missing)}"
            )
        names = ("coordinator", "num-processes", "process-id")
    else:
        coordinator, num_processes, process_id = (
            env.get(k) or None for k in (ENV_COORDINATOR, ENV_NUM_PROCESSES, ENV_PROCESS_ID)
        )
        names = (ENV_COORDINATOR, ENV_NUM_PROCESSES, ENV_PROCESS_ID)
    if coordinator is not None:
        coordinator = coordinator_address(names[0], coordinator)
    if num_processes is not None:
        num_processes = _whole(names[1], num_processes, 1)
    if process_id is not None:
        process_id = _whole(names[2], process_id, 0)
        if num_processes is not None and process_id >= num_processes:
            raise ValueError(f"{names[2]}: must satisfy 0 <= {names[2]} < {names[1]} ({num_processes}), got {process_id}")
    return Cluster(coordinator, num_processes, process_id)


def _reachable(address: str, timeout_s: float = 2.0) -> bool:
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return True
    except OSError:
        return False


def _give_up(c: Cluster, timeout_s: float, command: str):
    addr = c.coordinator or "the detected coordinator"
    if c.process_id != 0 and c.coordinator and not _reachable(c.coordinator):
        why = f"no coordinator answers at {addr} (is process 0 running there?)"
    else:
        why = f"not all {c.num_processes or 'the'} processes joined the coordinator at {addr}"
    sys.stdout.flush()
    print(
        f"{command}: error: coordinator: {why} within {timeout_s:g} s (--distributed-timeout); "
        "start every process of the study with the same --num-processes",
        file=sys.stderr,
        flush=True,
    )
    os._exit(JOIN_FAILED)


def initialize(
    c: Cluster = Cluster(), *, timeout_s: float = DEFAULT_TIMEOUT_S, command: str = "aligncore", share_cores: bool = True
) -> Cluster:
    """Join the study of :class:`Cluster` ``c`` (before JAX computes anything); the cluster as joined.

    With ``share_cores``, processes of the study on one host then split its cores
    (:func:`share_host_cores`).

    On a CPU, JAX's gloo collectives carry the exchanges. A study that cannot be joined within
    ``timeout_s`` seconds ends this process with exit status 2 and a message on stderr prefixed
    ``command``; ``timeout_s`` is also how long a silent process may go before the others count
    it as dead. Calling it again in a process already joined returns the cluster it joined.
    """
    import jax

    timeout_s = validate.positive("distributed-timeout", timeout_s)
    if jax.distributed.is_initialized():
        return Cluster(c.coordinator, *_joined_state())
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    watchdog = threading.Timer(timeout_s, _give_up, (c, timeout_s, command))
    watchdog.daemon = True
    watchdog.start()
    try:
        jax.distributed.initialize(
            c.coordinator,
            c.num_processes,
            c.process_id,
            initialization_timeout=math.ceil(timeout_s) + 30,
            heartbeat_timeout_seconds=max(2, math.ceil(timeout_s)),
        )
    except (ValueError, TypeError, RuntimeError) as e:
        raise ValueError(
            f"distributed: cannot join a study ({e}); give --coordinator, --num-processes and --process-id, "
            f"or set {ENV_COORDINATOR}, {ENV_NUM_PROCESSES} and {ENV_PROCESS_ID}"
        ) from None
    finally:
        watchdog.cancel()
    n, me = _joined_state()
    if c.num_processes is not None and n != c.num_processes:
        raise ValueError(
            f"num-processes: this process was started with {c.num_processes}, but the study's coordinator "
            f"expects {n}; start every process with the same --num-processes"
        )
    if share_cores:
        share_host_cores(timeout_s)
    return Cluster(c.coordinator, n, me)


def _joined_state():
    """(processes, this process's id) of the joined runtime, without starting JAX's backend."""
    from jax._src import distributed as jax_distributed

    state = jax_distributed.global_state
    return int(state.num_processes), int(state.process_id)


def share_host_cores(timeout_s: float = DEFAULT_TIMEOUT_S) -> list | None:
    """Pin this process to its share of the cores it shares with other processes of the study on its host.

    Call it after joining and before JAX's backend starts (:func:`initialize` does): XLA sizes its
    thread pools by the cores a process may run on: two processes x one device on two cores ran
    at 0.82x one process with two devices unpinned and at 0.98x pinned (benchmarks/distributed.py).
    Processes on one host whose CPU sets overlap (two local launches; not SLURM's bound tasks,
    which are disjoint already) split the union of their cores into equal consecutive parts in
    process order; every thread moves to its part, and
    threads started later inherit it. The host names and CPU sets go through the runtime's
    key-value store. Returns this process's cores, or None where nothing changed (alone on the
    host, already disjoint, fewer cores than processes, not Linux).
    """
    from jax._src import distributed as jax_distributed

    n, me = _joined_state()
    client = jax_distributed.global_state.client
    if n < 2 or client is None or not hasattr(os, "sched_setaffinity"):
        return None
    host = socket.gethostname()
    client.key_value_set(f"aligncore/cores/{me}", json.dumps([host, sorted(os.sched_getaffinity(0))]))
    rows = [json.loads(client.blocking_key_value_get(f"aligncore/cores/{p}", int(1000 * timeout_s))) for p in range(n)]
    peers = [(p, cpus) for p, (h, cpus) in enumerate(rows) if h == host]
    union = sorted(set().union(*(set(c) for _, c in peers)))
    if len(peers) < 2 or sum(len(c) for _, c in peers) == len(union) or len(union) < len(peers):
        return None
    mine = [int(x) for x in np.array_split(np.asarray(union), len(peers))[[p for p, _ in peers].index(me)]]
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), mine)
        except OSError:
            pass  # a thread that ended meanwhile
    return mine


def joined() -> bool:
    """Whether this process has joined a study with :func:`initialize` (JAX's runtime is up; starts no backend)."""
    import jax

    return jax.distributed.is_initialized()


def process_count() -> int:
    """Processes in this study (1 unless :func:`initialize` joined several)."""
    import jax

    return jax.process_count()


def process_index() -> int:
    """This process's id in the study (0 unless :func:`initialize` joined several)."""
    import jax

    return jax.process_index()


def is_multiprocess() -> bool:
    """Whether this process is one of several in a study (:func:`initialize` joined more than one)."""
    return process_count() > 1


def is_writer() -> bool:
    """Whether this process writes the study's files: process 0 (the only process without a study of several)."""
    return process_index() == 0


def _collective(fn, *args, **kw):
    try:
        return fn(*args, **kw)
    except Exception as e:  # gloo reports a closed peer as ValueError/XlaRuntimeError
        raise ProcessLost(
            f"distributed: another process of the study stopped answering ({type(e).__name__}: {str(e).splitlines()[0][:200]})"
        ) from None


def gather(tree):
    """Every process's ``tree`` of NumPy arrays (same shapes everywhere), stacked on a new leading axis."""
    from jax.experimental import multihost_utils

    return _collective(multihost_utils.process_allgather, tree)


def broadcast(tree):
    """Process 0's ``tree`` of arrays on every process (shapes must agree everywhere)."""
    from jax.experimental import multihost_utils

    return _collective(multihost_utils.broadcast_one_to_all, tree)


def gather_json(value) -> list:
    """Every process's JSON-ready ``value``, in process order (one value in a single process)."""
    if not is_multiprocess():
        return [value]
    data = np.frombuffer(json.dumps(value).encode(), np.uint8)
    n = gather(np.asarray(len(data), np.int64))
    padded = np.zeros(int(np.max(n)), np.uint8)
    padded[: len(data)] = data
    rows = gather(padded)
    return [json.loads(bytes(rows[p][: int(n[p])]).decode()) for p in range(len(n))]


def _digest(value) -> int:
    text = json.dumps(value, sort_keys=True, default=repr).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little", signed=True)


def check_same(settings: dict) -> None:
    """ValueError naming each setting in which some process differs from process 0 (all processes raise).

    ``settings``: name -> JSON-ready value (others are compared by ``repr``). Does nothing in a
    single process.
    """
    if not is_multiprocess():
        return
    keys = sorted(settings)
    head = gather(np.asarray([len(keys), _digest(keys)], np.int64))
    if not (head == head[0]).all():
        raise ValueError(
            "distributed: the processes hold different sets of settings (different aligncore versions?); "
            "run the same installation on every process"
        )
    d = gather(np.asarray([_digest(settings[k]) for k in keys], np.int64))
    differ = [k for j, k in enumerate(keys) if not (d[:, j] == d[0, j]).all()]
    if differ:
        procs = [p for p in range(len(d)) if (d[p] != d[0]).any()]
        raise ValueError(
            f"distributed: process(es) {', '.join(map(str, procs))} were started with settings that differ from "
            f"process 0's in: {', '.join(differ)} (here {differ[0]} = {settings[differ[0]]!r}); start every "
            "process with the same options"
        )


def template_partial(record_shapes: dict) -> BlockPartial:
    """A zero :class:`BlockPartial` of ``BLOCK`` runs with records of ``record_shapes`` (field -> (C, R, q) shape/dtype)."""
    runs = {f: np.zeros((BLOCK, *s.shape[1:]), s.dtype) for f, s in record_shapes.items()}
    return BlockPartial.of_runs(np.zeros(BLOCK, np.int64), runs)


def _pack(blocks: dict, template: BlockPartial, slots: int) -> dict:
    flat = template.to_npz()
    out = {k: np.zeros((slots, *np.shape(v)), np.asarray(v).dtype) for k, v in flat.items()}
    out["block_id"] = np.full(slots, -1, np.int64)
    for j, (b, p) in enumerate(sorted(blocks.items())):
        for k, v in p.to_npz().items():
            v = np.asarray(v)
            out[k][(j, *(slice(0, n) for n in v.shape))] = v
        out["block_id"][j] = b
    return out


def _unpack(packed: dict) -> dict:
    out = {}
    for p, j in zip(*np.nonzero(packed["block_id"] >= 0)):
        z = {k: v[p, j] for k, v in packed.items() if k != "block_id"}
        n = int(z["count"])
        z = {k: (v[:n] if k == "ids" or k.startswith("final_") else v) for k, v in z.items()}
        out[int(packed["block_id"][p, j])] = BlockPartial.from_npz(z)
    return out


def exchange_blocks(blocks: dict, template: BlockPartial, slots: int) -> dict:
    """The union over all processes of their ``blocks`` (block id -> BlockPartial), on every process, bit for bit.

    Every process pads its blocks to ``slots`` (the same everywhere, at least its number of
    blocks) of the shapes of ``template`` (:func:`template_partial`).
    """
    return _unpack(gather(_pack(blocks, template, slots)))


def share_blocks(blocks: dict, template: BlockPartial) -> dict:
    """Process 0's ``blocks`` (block id -> BlockPartial) on every process (the others' are ignored)."""
    n = int(broadcast(np.asarray(len(blocks), np.int64)))
    if n == 0:
        return {}
    packed = broadcast(_pack(blocks if is_writer() else {}, template, n))
    return _unpack({k: v[None] for k, v in packed.items()})
