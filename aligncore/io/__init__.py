"""File formats (IMU and scheme TOML, IMU logs and results as CSV, checkpoints), atomic writes, and caches.

The two compile caches on disk live here side by side: JAX's persistent compilation cache
(:mod:`.compile_cache`, which the CLI turns on) and the traced programs kept in its folder
(:mod:`.programs`).
"""
