"""``aligncore characterize``: its output set, and bad input exiting 2 with the file, the line and the column."""

import json
import math

import numpy as np
import pytest
from support import run_main

import aligncore as ac
from aligncore import cli
from aligncore.io import imu_files, output_sets


def _still_csv(path, n=3000, dt=0.01, turn_at=None):
    rng = np.random.default_rng(0)
    dth = 1e-5 * math.sqrt(dt) * rng.standard_normal((n, 3))
    dv = np.tile([0.0, 0.0, 9.79 * dt], (n, 1)) + 1e-4 * math.sqrt(dt) * rng.standard_normal((n, 3))
    if turn_at is not None:
        dth[turn_at : turn_at + 100, 2] += math.radians(90.0) / 100
    ac.write_imu_csv(path, np.arange(1, n + 1) * dt, dth, dv)


@pytest.mark.slow
def test_characterize_writes_imu_toml_allan_json_and_the_figure(tmp_path, capsys):
    _still_csv(tmp_path / "still.csv")
    code, out, err = run_main(
        cli.main, ["characterize", str(tmp_path / "still.csv"), "--out", str(tmp_path / "res"), "--base-spec", "paper"], capsys
    )
    assert code == 0, err
    assert (
        "gyro_x: white" in out and "given by paper: gyro_bias_dph" in out and "wrote imu.toml, allan.json, fig_allan.png" in out
    )
    output_sets.check(tmp_path / "res", ["imu.toml", "allan.json", "fig_allan.png"])
    spec = imu_files.load(tmp_path / "res" / "imu.toml")
    assert float(spec.gyro_bias_radps[0]) == pytest.approx(float(ac.load_imu("paper").gyro_bias_radps[0]))
    data = json.loads((tmp_path / "res" / "allan.json").read_text())
    assert data["axes"]["accel_z"]["terms"]["white"]["unit"] == "ug/sqrt(Hz)"
    assert "gyro_markov_dph: not measured" in err  # 30 s of white noise shows no drift


@pytest.mark.parametrize(
    "body, msg",
    [
        (
            "t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z\n0.01,0,0,0,0,0,0.0979\n0.02,0,x,0,0,0,0.0979\n",
            r"bad.csv: line 3, column 'dtheta_y': not a decimal number: 'x'",
        ),
        ("t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y\n0.01,0,0,0,0,0\n", r"bad.csv: line 1: missing column 'dv_z'"),
    ],
)
def test_bad_logs_exit_2_naming_the_file_line_and_column(tmp_path, capsys, body, msg):
    (tmp_path / "bad.csv").write_text(body)
    code, _, err = run_main(cli.main, ["characterize", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "res")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("aligncore characterize: error: ")
    import re

    assert re.search(msg, err), err
    assert not (tmp_path / "res").exists()


def test_a_turning_log_exits_2_naming_its_lines(tmp_path, capsys):
    _still_csv(tmp_path / "turns.csv", turn_at=1500)
    code, _, err = run_main(cli.main, ["characterize", str(tmp_path / "turns.csv"), "--out", str(tmp_path / "res")], capsys)
    assert code == 2
    assert "turns.csv: lines 1503-1802 (t = 15.01-18 s), columns dtheta_x,dtheta_y,dtheta_z: the IMU turns by 90 deg" in err
