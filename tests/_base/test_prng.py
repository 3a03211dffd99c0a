import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore._base import prng

KEYS = [jax.random.PRNGKey(s) for s in (0, 1, 42, 2**31 - 1, 2**32 + 5, -3)]


@pytest.mark.parametrize("data", [0, 1, 3, 12345, 2**32 - 1])
def test_fold_in_gives_jax_bits(data):
    for key in KEYS:
        np.testing.assert_array_equal(prng.fold_in(key, data), jax.random.fold_in(key, data))


def test_fold_in_of_traced_int64_data_wraps_as_jax_does():
    data = jnp.asarray([0, 7, 2**32 + 7, 2**40 + 99], jnp.int64)
    ours = jax.jit(jax.vmap(lambda d: prng.fold_in(KEYS[2], d)))(data)
    theirs = jax.jit(jax.vmap(lambda d: jax.random.fold_in(KEYS[2], d)))(data)
    np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("num", [1, 2, 7, 100])
def test_split_gives_jax_bits(num):
    for key in KEYS:
        np.testing.assert_array_equal(prng.split(key, num), jax.random.split(key, num))


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
@pytest.mark.parametrize("shape", [(), (1,), (3,), (6,), (10, 15), (4, 10, 9)])
def test_normal_gives_jax_bits(shape, dtype):
    for key in KEYS:
        ours, theirs = prng.normal(key, shape, dtype), jax.random.normal(key, shape, dtype)
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
        np.testing.assert_array_equal(ours, theirs)


def test_normal_gives_jax_bits_jitted_and_vmapped_over_many_keys():
    keys = jax.vmap(lambda i: jax.random.fold_in(KEYS[0], i))(jnp.arange(512, dtype=jnp.uint32))
    for dtype in (jnp.float32, jnp.float64):
        ours = jax.jit(jax.vmap(lambda k: prng.normal(prng.fold_in(k, 9), (10, 15), dtype)))(keys)
        theirs = jax.jit(jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(k, 9), (10, 15), dtype)))(keys)
        np.testing.assert_array_equal(ours, theirs)
        assert np.all(np.isfinite(ours)) and abs(float(ours.std()) - 1.0) < 0.01


def test_typed_threefry_keys_are_taken_and_other_keys_are_refused():
    typed = jax.random.key(42)
    np.testing.assert_array_equal(prng.normal(typed, (5,), jnp.float64), jax.random.normal(KEYS[2], (5,), jnp.float64))
    with pytest.raises(ValueError, match="rbg"):
        prng.fold_in(jax.random.key(0, impl="rbg"), 1)
    with pytest.raises(ValueError, match=r"uint32 \(2,\)"):
        prng.split(jnp.zeros(4, jnp.uint32))
    with pytest.raises(ValueError, match="dtype"):
        prng.normal(KEYS[0], (3,), jnp.float16)
    with pytest.raises(ValueError, match=r"keys: .*\(2, 2\)"):
        prng.normals(jnp.zeros((2, 2), jnp.uint32), (3,), jnp.float64)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_normals_of_many_keys_are_each_keys_jax_normals_in_a_row(dtype):
    sizes = (3, 3, 6, 1, 3)
    keys = jax.random.split(KEYS[3], len(sizes))
    theirs = jnp.concatenate([jax.random.normal(k, (n,), dtype) for k, n in zip(keys, sizes)])
    np.testing.assert_array_equal(prng.normals(keys, sizes, dtype), theirs)
    np.testing.assert_array_equal(jax.jit(lambda k: prng.normals(k, sizes, dtype))(keys), theirs)
