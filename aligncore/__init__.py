"""aligncore: a JAX simulator for the initial alignment of rotating inertial navigation systems.

Nothing here switches JAX to float64: entry points (CLI, tests, notebooks) call
:func:`enable_x64` explicitly.
"""


def enable_x64() -> None:
    """Switch JAX to float64, the precision navigation-grade numbers need."""
    import jax

    jax.config.update("jax_enable_x64", True)


__all__ = ["enable_x64"]
