"""Setup of every pytest session, the tests' and the docstring examples' alike.

JAX's persistent compilation cache: kept in the checkout's pytest cache between runs (a rerun
reads back what the last one compiled; most of a cold run is compiling), never the user's own,
and shared with the CLI subprocesses of the tests. `pytest --cache-clear` empties it,
ALIGNCORE_CACHE_DIR points it elsewhere, ALIGNCORE_NO_CACHE=1 turns it off.
"""

import gc
import os
from pathlib import Path

import jax
import pytest

from aligncore.io import compile_cache

if not os.environ.get(compile_cache.CACHE_DIR_ENV):
    os.environ[compile_cache.CACHE_DIR_ENV] = str(Path(__file__).resolve().parent / ".pytest_cache" / "d" / "aligncore")
compile_cache.enable()

# Entry point: float64 is switched on here, never as an import side effect of aligncore.
jax.config.update("jax_enable_x64", True)
# Two emulated CPU devices, so sharding across devices is tested on any machine.
jax.config.update("jax_num_cpu_devices", 2)


def _memory_map_limit() -> int | None:
    """The kernel's most memory mappings of one process (``vm.max_map_count``, 65530 by default); None off Linux."""
    try:
        return int(Path("/proc/sys/vm/max_map_count").read_text())
    except (OSError, ValueError):
        return None


def _memory_maps() -> int:
    with open("/proc/self/maps", "rb") as f:
        return sum(1 for _ in f)


_MAP_LIMIT = _memory_map_limit()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """After a test file, release every compiled program once the worker holds half the mappings a process may.

    Each XLA:CPU executable holds three memory mappings for as long as JAX's caches keep it,
    and a worker that runs hundreds of test files keeps thousands of them: at the kernel's
    ``vm.max_map_count`` the next compile's mmap fails and XLA segfaults inside
    ``backend_compile_and_load`` (the slow tier's crash, reproduced by filling the mappings
    with plain ``mmap`` before a jit). Below half of it, nothing is cleared and nothing recompiles.
    """
    yield
    if _MAP_LIMIT is not None and _memory_maps() > _MAP_LIMIT // 2:
        jax.clear_caches()
        gc.collect()
