"""The example of docs/characterize.md: a simulated static log of a known unit, characterized from the command line.

    .venv/bin/python benchmarks/characterize_example.py [--out docs/figures]

Simulates tests/studies/test_characterize.py's UNIT (ARW 0.001 deg/sqrt(h), gyro Markov drift 0.05 deg/h
over 20 s, VRW 50 ug/sqrt(Hz); seed 7; 2000 s at 50 Hz, aligncore's truth with per-sample noise), writes it
as a CSV, runs ``aligncore characterize LOG.csv --base-spec paper`` on it and copies fig_allan.png to
``--out``/fig_allan_example.png; prints the command's output and imu.toml.
"""

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aligncore as ac

ac.enable_x64()

import jax
import numpy as np

from aligncore import cli
from aligncore import filter as kf

UNIT = dict(
    gyro_arw_dpsh=0.001,
    gyro_markov_dph=0.05,
    gyro_markov_tau_s=20.0,
    accel_vrw_ug_rthz=50.0,
    gyro_bias_dph=0.01,
    accel_bias_ug=50.0,
)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "figures"))
    a = p.parse_args(argv)
    spec = ac.make_spec(**UNIT)
    setup = ac.make_setup(ac.load_scheme("static", 2000.0), spec)
    d, v = kf.measurements(setup, jax.random.PRNGKey(7), ac.RunConfig(time_s=2000.0, fs_hz=50.0, noise="per-sample"))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bench.csv"
        ac.write_imu_csv(log, np.arange(1, d.shape[0] + 1) / 50.0, d, v)
        rc = cli.main(["characterize", str(log), "--base-spec", "paper", "--out", str(Path(tmp) / "unit")])
        print((Path(tmp) / "unit" / "imu.toml").read_text())
        Path(a.out).mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(tmp) / "unit" / "fig_allan.png", Path(a.out) / "fig_allan_example.png")
    return rc


if __name__ == "__main__":
    sys.exit(main())
