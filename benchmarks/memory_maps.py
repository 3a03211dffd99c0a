"""Memory mappings per compiled program, and what XLA does at the kernel's bound (``vm.max_map_count``).

    .venv/bin/python benchmarks/memory_maps.py [--programs 300] [--fill 65400,60000]

First it compiles ``--programs`` distinct small jitted functions in this process and prints the
mappings (``/proc/self/maps``) they hold, per program, then after ``jax.clear_caches()`` (the
baseline, the process after its imports, is measured in the same run). Then, for each count in
``--fill``, a child process fills its own mappings with plain anonymous ``mmap`` pages up to that
count and compiles 20 programs: the child's exit (0, or the signal that ended it) is printed. A
test worker of the suite that kept every program it compiled reached 26-37 thousand mappings, so
``conftest.py`` clears JAX's caches once a worker holds half the bound (docs/tests_and_ci.md).
"""

import argparse
import signal
import subprocess
import sys
from pathlib import Path

_CHILD = """
import mmap, sys
import jax, jax.numpy as jnp
def maps():
    with open('/proc/self/maps', 'rb') as f:
        return sum(1 for _ in f)
keep, k = [], 0
while maps() < {fill}:
    for _ in range(500):  # alternate protections, so that the kernel cannot merge neighbouring pages
        keep.append(mmap.mmap(-1, 4096, prot=mmap.PROT_READ if k % 2 else mmap.PROT_READ | mmap.PROT_WRITE)); k += 1
for i in range(20):
    jax.jit(lambda x, i=i: jnp.cumsum(jnp.sin(x * i) @ x.T + i))(jnp.ones((20, 20))).block_until_ready()
print(maps())
"""


def _maps() -> int:
    with open("/proc/self/maps", "rb") as f:
        return sum(1 for _ in f)


def main(argv=None) -> int:
    """Print the mappings per program and each fill's outcome."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--programs", type=int, default=300, help="distinct programs to compile (default 300)")
    ap.add_argument("--fill", default="65400,60000", help="mapping counts a child fills before compiling, comma-separated")
    args = ap.parse_args(argv)
    if not Path("/proc/self/maps").exists():
        print("memory_maps: needs Linux's /proc/self/maps", file=sys.stderr)
        return 2
    import jax
    import jax.numpy as jnp

    limit = int(Path("/proc/sys/vm/max_map_count").read_text())
    x = jnp.ones(3)
    jax.jit(jnp.sin)(x).block_until_ready()
    base = _maps()
    kept = []
    for i in range(args.programs):
        f = jax.jit(lambda v, i=i: jnp.sin(v * i) + i)
        f(x).block_until_ready()
        kept.append(f)
    held = _maps()
    jax.clear_caches()
    cleared = _maps()
    print(f"vm.max_map_count {limit}; after imports {base} mappings")
    print(
        f"{args.programs} programs compiled: {held} mappings, {(held - base) / args.programs:.2f} per program; "
        f"after jax.clear_caches(): {cleared}"
    )
    for fill in (int(v) for v in args.fill.split(",")):
        p = subprocess.run([sys.executable, "-c", _CHILD.format(fill=fill)], capture_output=True, text=True)
        end = (
            f"exit 0 ({p.stdout.strip()} mappings at the end)"
            if p.returncode == 0
            else (f"killed by {signal.Signals(-p.returncode).name}" if p.returncode < 0 else f"exit {p.returncode}")
        )
        print(f"filled to {fill} mappings, then 20 compiles: {end}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
