"""Setup of every pytest session, the tests' and the docstring examples' alike.

JAX's persistent compilation cache: kept in the checkout's pytest cache between runs (a rerun
reads back what the last one compiled; most of a cold run is compiling), never the user's own,
and shared with the CLI subprocesses of the tests. `pytest --cache-clear` empties it,
ALIGNCORE_CACHE_DIR points it elsewhere, ALIGNCORE_NO_CACHE=1 turns it off.
"""

import os
from pathlib import Path

import jax

from aligncore.io import compile_cache

if not os.environ.get(compile_cache.CACHE_DIR_ENV):
    os.environ[compile_cache.CACHE_DIR_ENV] = str(Path(__file__).resolve().parent / ".pytest_cache" / "d" / "aligncore")
compile_cache.enable()

# Entry point: float64 is switched on here, never as an import side effect of aligncore.
jax.config.update("jax_enable_x64", True)
# Two emulated CPU devices, so sharding across devices is tested on any machine.
jax.config.update("jax_num_cpu_devices", 2)
