"""PRNG implementations for the Monte Carlo's noise draws: throughput and the determinism rule.

For each of JAX's implementations it draws what the per-step and the per-sample noise modes
draw in a 600 s study (per run and record block: fold_in(key, block), then 10 x 15 or
100 x 9 float32 normals), vmapped over 1,000 run keys inside one jit, and checks that run
i's numbers do not depend on the batch around it (run i alone, in a batch of 8, in a batch
of 1,000; the determinism rule of ``aligncore.studies.montecarlo``). Usage::

    python benchmarks/prng.py [--runs 1000] [--blocks 600]
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

IMPLS = ("threefry2x32", "threefry4x32", "philox2x32", "philox4x32", "rbg", "unsafe_rbg")


def draws(impl, n_runs, n_blocks, shape):
    def one(i):
        key = jax.random.fold_in(jax.random.fold_in(jax.random.key(0, impl=impl), i), 1)

        def block(acc, b):
            return acc + jnp.sum(jax.random.normal(jax.random.fold_in(key, b), shape, jnp.float32)), None

        return jax.lax.scan(block, jnp.float32(0), jnp.arange(n_blocks))[0]

    return jax.jit(jax.vmap(one)), jnp.arange(n_runs, dtype=jnp.uint32)


def first_block(impl, ids, shape):
    f = jax.jit(
        jax.vmap(
            lambda i: jax.random.normal(
                jax.random.fold_in(jax.random.fold_in(jax.random.fold_in(jax.random.key(0, impl=impl), i), 1), 0),
                shape,
                jnp.float32,
            )
        )
    )
    return np.asarray(f(jnp.asarray(ids, dtype=jnp.uint32)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--blocks", type=int, default=600)
    a = ap.parse_args()
    rows = []
    for impl in IMPLS:
        row = {"impl": impl}
        for mode, shape in (("per-step", (10, 15)), ("per-sample", (100, 9))):
            f, ids = draws(impl, a.runs, a.blocks, shape)
            f(ids).block_until_ready()
            t0 = time.perf_counter()
            f(ids).block_until_ready()
            dt = time.perf_counter() - t0
            row[f"{mode}_normals_per_s"] = a.runs * a.blocks * shape[0] * shape[1] / dt
            row[f"{mode}_s"] = dt
        alone = first_block(impl, [5], (10, 15))[0]
        in8 = first_block(impl, np.arange(8), (10, 15))[5]
        in1000 = first_block(impl, np.arange(1000), (10, 15))[5]
        row["run_bits_independent_of_batch"] = bool(np.array_equal(alone, in8) and np.array_equal(alone, in1000))
        rows.append(row)
        print(json.dumps(row), flush=True)
    base = rows[0]["per-step_normals_per_s"]
    print(f"{'impl':>13} {'per-step normals/s':>19} {'x threefry':>10} {'per-sample normals/s':>21} {'batch-independent':>17}")
    for r in rows:
        print(
            f"{r['impl']:>13} {r['per-step_normals_per_s']:>19.3g} {r['per-step_normals_per_s'] / base:>10.2f} "
            f"{r['per-sample_normals_per_s']:>21.3g} {str(r['run_bits_independent_of_batch']):>17}"
        )


if __name__ == "__main__":
    main()
