"""The draws of every run: JAX's threefry2x32 bits, written out so that they compile fast.

On a CPU, JAX lowers threefry as a rolled loop of its 20 rounds with the rotation counts as
loop data, and XLA compiles each draw into kernels of 0.1-0.6 MB of LLVM IR: one (8, 10, 15)
draw of 8 runs compiled for 1.1 s, and the draws were a third of the chunk program's IR. The
same rounds written out with constant rotations compile into one small kernel (0.14 s) and
give the same bits.

:func:`fold_in`, :func:`split`, :func:`normal` and :func:`normals` return the bits of ``jax.random``'s with its
default implementation (threefry2x32, ``jax_threefry_partitionable``, the default since JAX
0.5) for a raw key (uint32 (2,), as ``jax.random.PRNGKey`` makes) or a typed threefry key;
``tests/_base/test_prng.py`` holds them to ``jax.random`` bit for bit. A run's numbers therefore do not
depend on ``jax_threefry_partitionable``.
"""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

_U32 = jnp.uint32
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))  # Threefry-2x32, Salmon et al. (2011)
_PARITY = 0x1BD11BDA


def key_data(key) -> jnp.ndarray:
    """The uint32 (2,) data of a threefry2x32 key, raw or typed; ValueError for any other key."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        impl = str(jax.random.key_impl(key))
        if "threefry2x32" not in impl:
            raise ValueError(f"key: aligncore draws with threefry2x32, got a {impl} key")
        key = jax.random.key_data(key)
    if key.shape != (2,) or key.dtype != jnp.uint32:
        raise ValueError(f"key: expected a threefry2x32 key (uint32 (2,), jax.random.PRNGKey), got {key.dtype} {key.shape}")
    return key


def threefry2x32(k0, k1, x0, x1):
    """Threefry-2x32 (20 rounds) of the counter words ``x0``, ``x1`` under the key words ``k0``, ``k1``.

    All four are uint32 arrays that broadcast together.
    """
    ks = (k0, k1, k0 ^ k1 ^ _U32(_PARITY))
    x0, x1 = x0 + ks[0], x1 + ks[1]
    for g in range(5):
        for r in _ROTATIONS[g % 2]:
            x0 = x0 + x1
            x1 = ((x1 << _U32(r)) | (x1 >> _U32(32 - r))) ^ x0
        x0, x1 = x0 + ks[(g + 1) % 3], x1 + ks[(g + 2) % 3] + _U32(g + 1)
    return x0, x1


def fold_in(key, data):
    """``jax.random.fold_in(key, data)``: a new raw key from ``key`` and an integer ``data`` (taken modulo 2^32)."""
    return _fold_in(key, jnp.asarray(data, dtype=_U32))


@jax.jit
def _fold_in(key, data):
    key = key_data(key)
    y0, y1 = threefry2x32(key[0], key[1], _U32(0), data)
    return jnp.stack([y0, y1])


def _counters(shape):
    n = math.prod(shape)
    if n >= 2**32:
        raise ValueError(f"shape: at most 2^32 - 1 draws at once, got {shape}")
    return jnp.zeros(shape, _U32), jnp.arange(n, dtype=_U32).reshape(shape)


@partial(jax.jit, static_argnums=1)
def split(key, num: int = 2):
    """``jax.random.split(key, num)``: ``num`` raw keys (num, 2)."""
    key = key_data(key)
    y0, y1 = threefry2x32(key[0], key[1], *_counters((num,)))
    return jnp.stack([y0, y1], axis=1)


def _bits(k0, k1, x0, x1, dtype):
    """Random bits of the width of ``dtype`` at the counters ``(x0, x1)``, as jax.random draws them for it."""
    y0, y1 = threefry2x32(k0, k1, x0, x1)
    if dtype == np.float32:
        return y0 ^ y1
    return (y0.astype(jnp.uint64) << jnp.uint64(32)) | y1.astype(jnp.uint64)


def _normal_of_bits(bits, dtype):
    nbits, nmant, uint = (32, 23, jnp.uint32) if dtype == np.float32 else (64, 52, jnp.uint64)
    mantissa = (bits >> uint(nbits - nmant)) | uint(np.array(1.0, dtype).view(uint))
    unit = lax.bitcast_convert_type(mantissa, dtype) - dtype.type(1.0)  # [0, 1)
    lo = np.nextafter(dtype.type(-1.0), dtype.type(0.0))
    u = lax.max(dtype.type(lo), unit * (dtype.type(1.0) - lo) + lo)  # (-1, 1)
    return dtype.type(np.sqrt(2)) * lax.erf_inv(u)


def _float_dtype(dtype):
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"dtype: float32 or float64, got {dtype}")
    return dtype


def normal(key, shape, dtype):
    """``jax.random.normal(key, shape, dtype)``: standard normals of ``shape``, float32 or float64."""
    return _normal(key, tuple(shape), _float_dtype(dtype))


@partial(jax.jit, static_argnums=(1, 2))
def _normal(key, shape, dtype):
    key = key_data(key)
    return _normal_of_bits(_bits(key[0], key[1], *_counters(shape), dtype), dtype)


def normals(keys, sizes, dtype):
    """``[normal(keys[i], (sizes[i],), dtype) for i]`` concatenated, (sum(sizes),), in one threefry and one transform.

    Args:
        keys: raw keys (len(sizes), 2).
        sizes: how many normals each key draws (static).
        dtype: float32 or float64.
    """
    return _normals(keys, tuple(sizes), _float_dtype(dtype))


@partial(jax.jit, static_argnums=(1, 2))
def _normals(keys, sizes, dtype):
    if keys.shape != (len(sizes), 2) or keys.dtype != jnp.uint32:
        raise ValueError(f"keys: expected raw threefry2x32 keys (uint32 ({len(sizes)}, 2)), got {keys.dtype} {keys.shape}")
    total = sum(sizes)
    k0, k1 = (jnp.repeat(keys[:, i], np.asarray(sizes), total_repeat_length=total) for i in (0, 1))
    counters = np.concatenate([np.arange(n, dtype=np.uint32) for n in sizes])
    return _normal_of_bits(_bits(k0, k1, _U32(0), jnp.asarray(counters), dtype), dtype)
