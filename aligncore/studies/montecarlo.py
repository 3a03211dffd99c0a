"""Monte Carlo engine: many alignment runs in parallel, in chunks, with exact statistics.

Run i of a study uses the key ``fold_in(PRNGKey(seed), i)`` (made inside the chunk program
from the run id): it is bit-identical whatever the chunk size, device count or process split,
because every chunk is padded to a multiple of ``LANES`` runs per device (XLA's vectorised
loops give identical bits in every lane of a full SIMD width, but not in a remainder loop).
The chunks of a study are evened out and padded to one shape (:func:`balanced_chunk`), so a
study compiles one chunk program, the same on every device: a chunk is split over the devices,
each running the one-device program on its part. Over several processes (:mod:`.distributed`)
each process runs its share of the chunks on its own devices.

Statistics are exact under any split as well: per-record sums are formed over fixed
blocks of ``BLOCK`` consecutive run ids (one ``np.sum`` per block), and block partials
are added in block order. A run range must therefore start and end on a block
boundary (or end at the end of the study); :func:`merge` of the parts of a study
returns the single-process result bit for bit.

In the default nominal-covariance mode the Riccati pass runs once per scheme and only
state propagation runs per run (about 8x cheaper than a per-run covariance:
docs/per_run_covariance.md).
"""

import hashlib
import math
import os
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import filter as kf
from .._base import prng, validate
from .._base.arrays import host_array
from ..io import programs
from . import distributed
from .statistics import BLOCK, BlockPartial, Stats, stats_of_blocks

LANES = 8
#: Most runs in one study (the final records of 10^7 runs take about 2 GB).
MAX_RUNS = 10_000_000


#: Largest chunk per CPU device. From 1,024 runs on, XLA:CPU compiles the chunk into code whose
#: bits differ (3e-16 rad in the first record of every run, measured 2026-12-17 with jaxlib
#: 0.10.2, the same in either noise mode; 104 to 512 runs agree bit for bit, with one or two
#: emulated devices), so a chunk keeps below it and run i stays the same for any chunk size. 512 runs reach 98 % of the throughput
#: of 1,024 (4.81e6 against 4.92e6 run-steps/s, 60 s three-position runs, one device).
MAX_CHUNK_PER_DEVICE = 512


def chunk_cap(n_devices: int) -> int:
    """Most runs per chunk on ``n_devices`` devices, before the memory limit.

    512 per CPU device (``MAX_CHUNK_PER_DEVICE``), no cap on an accelerator (there only the
    memory bounds a chunk), in either covariance mode. The per-run covariance mode once had
    its own cap (64 runs on one CPU device): its batched LAPACK calls (the health check's
    ``eigh``, the triangular solves) deadlocked XLA:CPU's thread pool above it. Its Kalman
    step is now written out (:func:`aligncore.filter.kalman.accumulate_rows`), a run holds
    no custom call, and nothing in the chunk program can block (tests/studies/test_montecarlo_watchdog.py).
    """
    return MAX_CHUNK_PER_DEVICE * n_devices if jax.devices()[0].platform == "cpu" else MAX_RUNS


#: Share of the machine's available memory the records of one chunk may take.
CHUNK_MEMORY_SHARE = 0.25
#: Copies of a chunk's records alive at once (the next chunk's device output, this one's device
#: output, host array, block assembly).
RECORD_COPIES = 4


def available_memory_bytes() -> int:
    """Memory available for a chunk's records, bytes.

    On an accelerator: the first device's free memory (``bytes_limit - bytes_in_use`` of its
    memory stats). On a CPU: Linux MemAvailable, else physical memory, 8 GiB if unknown.
    """
    dev = jax.devices()[0]
    if dev.platform != "cpu":
        stats = dev.memory_stats() or {}
        if "bytes_limit" in stats:
            return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return 8 << 30


def record_bytes_per_run(cfg: kf.RunConfig) -> int:
    """Bytes of one run's records in a chunk, all copies counted (``RECORD_COPIES``)."""
    n = kf.n_states(cfg.filter)
    per_record = 1 + 3 + 3 + 2 * n + 3 + (0 if cfg.filter.covariance == "nominal" else n + 8)  # t, phi, euler, est, error, nees
    return RECORD_COPIES * 8 * per_record * (kf.config.steps(cfg).n_records - kf.config.coarse_records(cfg))


def memory_chunk_limit(cfg: kf.RunConfig, available_bytes: int | None = None) -> int:
    """Most runs per chunk whose records fit ``CHUNK_MEMORY_SHARE`` of the available memory (>= LANES).

    :func:`simulate` caps its chunk to it: a chunk never changes a run's bits, so a study too
    large for one chunk (10^6 runs asked as one) runs in several instead of running out of memory.
    """
    avail = available_memory_bytes() if available_bytes is None else available_bytes
    return max(LANES, int(CHUNK_MEMORY_SHARE * avail // record_bytes_per_run(cfg)) // LANES * LANES)


def run_key(seed: int, run_id):
    """The PRNG key of run ``run_id`` of the study seeded ``seed``: ``fold_in(PRNGKey(seed), run_id)``."""
    return prng.fold_in(jax.random.PRNGKey(seed), run_id)


def check_range(n_runs, run_start, run_stop):
    """(start, stop) of a run range, validated against the block rule."""
    if not validate.is_whole(n_runs) or n_runs < 1:
        raise ValueError(f"runs: must be a whole number >= 1, got {n_runs!r}")
    n_runs = int(n_runs)  # a NumPy integer (np.int64(10)) is a whole number too
    if n_runs > MAX_RUNS:
        raise ValueError(
            f"runs: at most {MAX_RUNS:,} per study (each keeps its final records: about "
            f"{n_runs * 200 / 1e9:.3g} GB for {n_runs:,}); split it with run_range and merge the parts, got {n_runs}"
        )
    start = 0 if run_start is None else run_start
    stop = n_runs if run_stop is None else run_stop
    if not (0 <= start < stop <= n_runs):
        raise ValueError(f"run_range: must satisfy 0 <= start < stop <= runs ({n_runs}), got {start}:{stop}")
    if start % BLOCK or (stop % BLOCK and stop != n_runs):
        raise ValueError(f"run_range: {start}:{stop} must start and end on a multiple of {BLOCK} runs (or at the study's end)")
    return start, stop


def _per_run(setup, cfg, cov, key):
    res = kf.run(setup, key, cfg, cov)
    r = res.record
    out = {"phi": r.phi_rad, "euler": r.euler_err_rad, "error": r.error, "nees": jnp.stack(r.consistency, -1)}
    if cov is None:
        out["sigma2"] = res.sigma**2
        out.update(health_min_pivot=res.health.min_pivot, health_sym_err=res.health.sym_err, health_nan=res.health.nan)
    return out


def _batched(cfg):
    """The chunk program: (setup, cov, seed, run ids (C,) uint32) -> per-run records; each run's key is made inside."""

    def chunk(setup, cov, seed, run_ids):
        keys = jax.vmap(lambda i: run_key(seed, i))(run_ids)
        return jax.vmap(lambda key: _per_run(setup, cfg, cov, key))(keys)

    return programs.jit_on_disk("chunk", chunk, cfg)


_COMPILED = {}


def _chunk_fn(cfg):
    """One jitted function per run configuration; jit itself follows the keys' sharding."""
    if ("chunk", cfg) not in _COMPILED:
        _COMPILED["chunk", cfg] = _batched(cfg)
    return _COMPILED["chunk", cfg]


def _nominal_covariance(setup, cfg):
    """:func:`aligncore.filter.nominal_covariance`, its traced program kept on disk with the chunk's."""
    if ("covariance", cfg) not in _COMPILED:
        _COMPILED["covariance", cfg] = programs.jit_on_disk("nominal_covariance", lambda su: kf.nominal_covariance(su, cfg), cfg)
    return _COMPILED["covariance", cfg](setup)


def _on_devices(run_ids: np.ndarray, shared, n_devices: int) -> list:
    """(ids, shared) for each of the first ``n_devices`` local devices: an equal slice of ``run_ids``, a copy of ``shared``.

    Every device runs the one-device chunk program on its slice, not one program partitioned
    over the devices: XLA compiles a partitioned program into other fusions (510 against 506
    loop fusions for the per-run covariance mode, measured 2026-12-24), whose bits differ from
    one device's, while the one-device program is the same executable on every device. Run i is
    therefore the same bits for any device count by construction, in either covariance mode.
    The devices run their slices at once (dispatch returns before the work is done).
    """
    devices = jax.local_devices()[:n_devices]
    parts = np.split(run_ids, len(devices))
    return [(jax.device_put(part, d), jax.device_put(shared, d)) for part, d in zip(parts, devices)]


def balanced_chunk(total: int, chunk_size: int, width: int) -> int:
    """Runs per chunk for ``total`` runs in chunks of at most ``chunk_size``, all chunks as equal as they can be.

    As few chunks as ``chunk_size`` allows, each a multiple of ``width`` (lanes x devices) where
    that stays within ``chunk_size``: every chunk is then padded to one shape, so a study
    compiles one chunk program, not a second one for a short last chunk.
    """
    n_chunks = max(1, math.ceil(total / chunk_size))
    even = math.ceil(total / n_chunks)
    return min(chunk_size, math.ceil(even / width) * width)


def dispatch_chunk(setup, cfg, cov, seed, run_ids, n_devices=1, pad_to=0):
    """Start the runs ``run_ids`` on the first ``n_devices`` local devices; return at once: (ids, each device's records).

    The runs are padded to at least ``pad_to`` and to full lanes on every device.
    """
    ids = np.asarray(run_ids, dtype=np.int64)
    width = LANES * n_devices
    pad = max(pad_to - len(ids), 0)
    pad += (-(len(ids) + pad)) % width
    padded = np.concatenate([ids, np.full(pad, ids[-1])]) if pad else ids
    fn = _chunk_fn(cfg)
    parts = _on_devices(host_array(padded, np.uint32), (setup, cov), n_devices)
    return ids, [fn(*shared, np.int64(seed), part) for part, shared in parts]


def collect_chunk(dispatched) -> tuple[np.ndarray, dict]:
    """Wait for a :func:`dispatch_chunk` and return (ids, NumPy dict of (C, R, q) records)."""
    ids, outs = dispatched
    return ids, {f: np.concatenate([np.asarray(o[f]) for o in outs])[: len(ids)] for f in outs[0]}


def run_chunk(setup, cfg, cov, seed, run_ids, n_devices=1):
    """Per-run records of ``run_ids`` (NumPy dict of (C, R, q)), padded internally to full lanes."""
    return collect_chunk(dispatch_chunk(setup, cfg, cov, seed, run_ids, n_devices))[1]


class _ExecutionFields(NamedTuple):
    chunk_size: int | None
    n_devices: int


class Execution(_ExecutionFields):
    """How a Monte Carlo runs (never what it computes: run i's bits do not depend on it).

    Args:
        chunk_size: runs vmapped together, or None (default): as many as allowed. A chunk is
            always capped by :func:`chunk_cap` and by what fits the machine's memory
            (:func:`memory_chunk_limit`); progress is reported after each chunk.
        n_devices: local devices the runs of a chunk are split over (each runs the one-device program on its part).

    Example:
        >>> Execution(chunk_size=0)
        Traceback (most recent call last):
        ValueError: chunk_size: must be a whole number >= 1, got 0
    """

    __slots__ = ()

    def __new__(cls, chunk_size: int | None = None, n_devices: int = 1):
        """Check both arguments: whole numbers >= 1 (chunk_size also None), else ValueError naming the argument."""
        for name, v in (("chunk_size", 1 if chunk_size is None else chunk_size), ("n_devices", n_devices)):
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name}: must be a whole number >= 1, got {v!r}")
        return super().__new__(cls, chunk_size, n_devices)

    def _replace(self, **changes) -> "Execution":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)


class Progress(NamedTuple):
    """Where a Monte Carlo stands: ``done`` of ``total`` runs to compute after ``elapsed_s`` s."""

    done: int
    total: int
    elapsed_s: float

    @property
    def runs_per_s(self) -> float:
        """Runs computed per second so far (NaN before any time has passed)."""
        return self.done / self.elapsed_s if self.elapsed_s > 0 else float("nan")

    @property
    def remaining_s(self) -> float:
        """Estimated time to finish the remaining runs, s (NaN before the first run is done)."""
        return (self.total - self.done) / self.runs_per_s if self.done else float("nan")


def check_execution(execution: Execution) -> Execution:
    """``execution`` if it is an Execution whose devices this process has, else ValueError."""
    if not isinstance(execution, Execution):
        raise ValueError(f"execution: expected an Execution, got {execution!r}")
    if execution.n_devices > len(jax.local_devices()):
        raise ValueError(f"devices: must be between 1 and {len(jax.local_devices())}, got {execution.n_devices!r}")
    return execution


def simulate(
    setup: kf.AlignSetup,
    cfg: kf.RunConfig,
    n_runs: int,
    *,
    seed: int = 0,
    run_range: tuple | None = None,
    execution: Execution = Execution(),
    progress: Callable[[Progress], None] | None = None,
    on_block: Callable | None = None,
    done_blocks: dict | None = None,
) -> Stats:
    """Monte Carlo of ``n_runs`` alignments of ``setup`` and their exact statistics.

    Args:
        setup: what is simulated (:func:`aligncore.filter.make_setup`).
        cfg: static run settings.
        n_runs: runs in the study; run i uses the key ``fold_in(PRNGKey(seed), i)``.
        seed: the study's seed.
        run_range: ``(start, stop)``: only these run ids (multiples of ``BLOCK``), for studies
            split over processes (:func:`merge` joins them); default all.
        execution: chunking and devices (:class:`Execution`).
        progress: called after every chunk with a :class:`Progress`.
        on_block: ``on_block(block_id, partial)`` as each statistics block completes (for
            checkpointing).
        done_blocks: block ids already finished -> their partials (a resumed study skips them).

    Returns:
        The study's :class:`Stats`.
    """
    start, stop = check_range(n_runs, *(run_range or (None, None)))
    validate.seed("seed", seed)
    chunk_size, n_devices = check_execution(execution)
    kf.config.steps(cfg)
    kf.config.check_start(setup, cfg)
    nominal = cfg.filter.covariance == "nominal"
    chunk_size = min(chunk_size or MAX_RUNS, chunk_cap(n_devices))
    chunk_size = min(chunk_size, memory_chunk_limit(cfg))
    cov = _nominal_covariance(setup, cfg) if nominal else None
    done_blocks = dict(done_blocks or {})
    if distributed.is_multiprocess():
        blocks = _run_processes(
            setup, cfg, cov, seed, n_runs, start, stop, chunk_size, n_devices, progress, on_block, done_blocks
        )
    else:
        blocks = _run_local(setup, cfg, cov, seed, start, stop, chunk_size, n_devices, progress, on_block, done_blocks)
    t_s = (
        np.arange(kf.config.coarse_records(cfg) + 1, kf.config.steps(cfg).n_records + 1) / cfg.record_hz
    )  # from power-on, coarse window included
    shared = (np.asarray(cov.sigma), kf.Health(*(np.asarray(h) for h in cov.health))) if nominal else (None, None)
    return stats_of_blocks(t_s, blocks, *shared)


def _runs_of(block_ids, start, stop) -> list:
    """The run ids of the blocks ``block_ids`` within the range [start, stop), in order."""
    return [i for b in block_ids for i in range(max(b * BLOCK, start), min((b + 1) * BLOCK, stop))]


def _run_local(setup, cfg, cov, seed, start, stop, chunk_size, n_devices, progress, on_block, done_blocks) -> dict:
    """Every block of the range in this process: block id -> BlockPartial (``done_blocks`` included)."""
    blocks = {}
    pending = []
    t0 = time.perf_counter()
    todo = [b for b in range(start // BLOCK, math.ceil(stop / BLOCK)) if b not in done_blocks]
    run_ids = _runs_of(todo, start, stop)
    total = len(run_ids)
    chunk_size = balanced_chunk(total, chunk_size, LANES * n_devices)
    starts = range(0, total, chunk_size) if total else ()  # every block resumed: nothing to run (chunk_size is 0)

    def dispatch(c0):
        return dispatch_chunk(setup, cfg, cov, seed, run_ids[c0 : c0 + chunk_size], n_devices, pad_to=chunk_size)

    # one chunk in flight while the previous one is collected: the devices never wait for the host
    inflight = dispatch(0) if total else None
    for c0 in starts:
        done = inflight
        nxt = c0 + chunk_size
        inflight = dispatch(nxt) if nxt < total else None
        pending.append(collect_chunk(done))
        pending = _flush(pending, blocks, stop, on_block)
        if progress is not None:
            progress(Progress(min(nxt, total), total, time.perf_counter() - t0))
    assert not pending or all(len(p[0]) == 0 for p in pending)
    blocks.update(done_blocks)
    return blocks


def _arrays_digest(tree) -> list:
    return [hashlib.sha256(np.ascontiguousarray(np.asarray(x)).tobytes()).hexdigest()[:16] for x in jax.tree.leaves(tree)]


def _run_processes(setup, cfg, cov, seed, n_runs, start, stop, chunk_size, n_devices, progress, on_block, done_blocks) -> dict:
    """Every block of the range, computed by all processes of a study together: block id -> BlockPartial, on each process.

    Each process takes an equal share of the blocks to do and runs them on its own devices
    (:func:`dispatch_chunk`), chunk by chunk in step with the others (every chunk has the same
    shape everywhere); after each chunk the blocks finished anywhere go to every process.
    Process 0's ``done_blocks`` (a resumed study) are shared first; the others' are ignored.
    """
    n_proc, me = jax.process_count(), jax.process_index()
    distributed.check_same(
        {
            "runs": n_runs,
            "seed": seed,
            "run_range": [start, stop],
            "devices": n_devices,
            "run_config": repr(cfg),
            "setup": _arrays_digest(setup),
        }
    )
    width = LANES * n_devices
    chunk = int(np.min(distributed.gather(np.asarray(chunk_size, np.int64))))  # memory limits differ a little per process
    shapes = jax.eval_shape(_chunk_fn(cfg), setup, cov, np.int64(seed), jax.ShapeDtypeStruct((width,), jnp.uint32))
    template = distributed.template_partial(shapes)
    blocks = distributed.share_blocks(done_blocks if me == 0 else {}, template)
    todo = [b for b in range(start // BLOCK, math.ceil(stop / BLOCK)) if b not in blocks]
    shares = [_runs_of(p.tolist(), start, stop) for p in np.array_split(np.asarray(todo, np.int64), n_proc)]
    counts, mine = [len(r) for r in shares], shares[me]
    chunk = balanced_chunk(max(max(counts), 1), max(chunk, width), width)
    total, n_chunks = sum(counts), max(math.ceil(n / chunk) for n in counts)
    slots = (chunk + BLOCK - 1) // BLOCK + 1  # most blocks one chunk can finish on one process
    pending = []
    t0 = time.perf_counter()

    def dispatch(c0):
        ids = mine[c0 : c0 + chunk]
        return dispatch_chunk(setup, cfg, cov, seed, ids, n_devices, pad_to=chunk) if ids else (np.zeros(0, np.int64), [])

    inflight = dispatch(0) if n_chunks else None
    for c in range(n_chunks):
        done = inflight
        nxt = (c + 1) * chunk
        inflight = dispatch(nxt) if c + 1 < n_chunks else None
        new = {}
        if len(done[0]):
            pending.append(collect_chunk(done))
            pending = _flush(pending, new, stop, None)
        assert len(new) <= slots
        got = distributed.exchange_blocks(new, template, slots)
        for b in sorted(got):
            blocks[b] = got[b]
            if on_block is not None:
                on_block(b, got[b])
        if progress is not None:
            progress(Progress(sum(min(nxt, n) for n in counts), total, time.perf_counter() - t0))
    assert not pending
    return blocks


def _flush(pending, blocks, stop, on_block):
    """Move every completed block of ``pending`` runs into ``blocks``."""
    ids = np.concatenate([p[0] for p in pending])
    data = {f: np.concatenate([p[1][f] for p in pending]) for f in pending[0][1]}
    keep = np.ones(len(ids), bool)
    for b in np.unique(ids // BLOCK):
        want = np.arange(b * BLOCK, min((b + 1) * BLOCK, stop))
        sel = np.isin(ids, want)
        if sel.sum() == len(want):
            order = np.argsort(ids[sel])
            part = {f: v[sel][order] for f, v in data.items()}
            blocks[int(b)] = BlockPartial.of_runs(want, part)
            if on_block is not None:
                on_block(int(b), blocks[int(b)])
            keep &= ~sel
    return [(ids[keep], {f: v[keep] for f, v in data.items()})] if keep.any() else []
