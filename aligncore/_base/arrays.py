"""Host values (Python numbers and sequences, NumPy arrays) as JAX arrays, converted without a program.

``jnp.asarray`` of a list, of a NumPy array without a dtype, or into another dtype, compiles and
runs a one-operation program (``convert_element_type``, ``stage``) the first time in a process:
20-40 ms each on the 2-core CPU, read back from the persistent cache in every later process.
A two-scheme ``compare`` made 27 of them building its setups, before its first real program.
:func:`host_array` converts on the host with NumPy and hands JAX a buffer of the final dtype,
which JAX takes without a program.
"""

import jax
import jax.numpy as jnp
import numpy as np


def host_array(x, dtype=None) -> jax.Array:
    """``x`` as a JAX array of ``dtype``, converted on the host.

    Args:
        x: a number, a (nested) sequence, a NumPy array, or a JAX array (a traced one too:
            it is then converted by ``jnp.asarray``, inside the trace).
        dtype: the dtype (default JAX's default float: float64 under x64, else float32),
            canonicalised as JAX does (float64 becomes float32 without x64).

    Returns:
        The array, with the values NumPy's ``asarray`` gives for ``dtype``.

    Example:
        >>> host_array([1, 2], "float32").dtype
        dtype('float32')
    """
    dt = jax.dtypes.canonicalize_dtype(np.float64 if dtype is None else dtype)
    if isinstance(x, jax.Array):
        return jnp.asarray(x, dtype=dt)
    return jnp.asarray(np.asarray(x, dtype=dt), dtype=dt)
