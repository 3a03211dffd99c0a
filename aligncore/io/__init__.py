"""File formats (IMU and scheme TOML, IMU logs and results as CSV, checkpoints) and atomic writes."""
