"""compare on a swaying base (--base FILE.toml), and the base file's errors."""

import pytest

import aligncore as ac
from aligncore import filter as kf
from aligncore.cli import parser
from aligncore.io import base_files
from aligncore.physics import earth
from aligncore.physics import sensor_errors as se
from aligncore.physics import sway as sw
from aligncore.studies import scheme_runs
from aligncore.studies.outputs import filter_sigma_final

BASE = """[sway]
amplitude_deg = [2.0, 3.0, 1.0]   # pitch, roll, yaw
period_s = [6.0, 8.0, 10.0]
phase_deg = [0.0, 30.0, 60.0]
lever_arm_m = [0.3, 0.5, 1.0]
"""


def test_base_file_round_trips(tmp_path):
    p = tmp_path / "base.toml"
    p.write_text(BASE)
    s = base_files.load(p)
    assert sw.to_dict(s)["lever_arm_m"] == [0.3, 0.5, 1.0]
    base_files.save(s, tmp_path / "again.toml")
    assert sw.to_dict(base_files.load(tmp_path / "again.toml")) == sw.to_dict(s)


@pytest.mark.parametrize(
    "text, message",
    [
        (
            BASE.replace("period_s = [6.0, 8.0, 10.0]", "period_s = [6.0, 0.0, 10.0]"),
            r"base.toml: sway.period_s\[1\] \(roll\): must be >= 0.5, got 0",
        ),
        (BASE.replace("amplitude_deg", "amplitude"), r"base.toml: \[sway\]: unknown key 'amplitude'"),
        (BASE.replace("amplitude_deg = [2.0, 3.0, 1.0]   # pitch, roll, yaw\n", ""), r"base.toml: sway.amplitude_deg: missing"),
        (BASE.replace("[sway]", "[swya]"), r"base.toml: unknown key 'swya'"),
        (BASE.replace("[0.3, 0.5, 1.0]", '"far"'), r"base.toml: sway.lever_arm_m: expected a number or 3 numbers, got 'far'"),
        (BASE.replace("= [6.0", "= [6.0,,"), r"base.toml: not valid TOML: .*line 3"),
    ],
)
def test_base_file_errors_name_the_file_key_and_value(tmp_path, text, message):
    p = tmp_path / "base.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=message):
        base_files.load(p)


@pytest.mark.slow
def test_compare_on_a_swaying_base_with_a_lever_arm(tmp_path):
    """2 runs x 60 s, paper IMU, sway 2/3/1 deg with a 1.2 m lever arm: the heading within a few filter sigma.

    The same Monte Carlo without the lever-arm compensation (the filter's tuning without it)
    reads the sway velocity as INS error. Measured (seed 0, nominal covariance): with it, yaw
    rms 38.8" at a filter sigma of 271"; without, 2138" at a filter sigma of 43.8" (49 of its sigma).
    """
    p = tmp_path / "base.toml"
    p.write_text(BASE)
    f = kf.FilterConfig(specific_force="measured")
    study = ac.compare(["two-position"], runs=2, time_s=60.0, filter=f, base=str(p))
    r = study.result("two-position")
    sigma = filter_sigma_final(r.summary)["phi_U"]
    assert r.final["yaw"]["rms"] < 3 * sigma
    assert study.settings["base"]["sway"]["lever_arm_m"] == [0.3, 0.5, 1.0]
    cfg = kf.RunConfig(filter=f, time_s=60.0)
    bare = scheme_runs.run_scheme(
        r.scheme, se.preset("paper"), earth.site(), kf.make_tuning(se.preset("paper")), cfg, 2, sway=base_files.load(p)
    )
    assert bare.final["yaw"]["rms"] > 10 * r.final["yaw"]["rms"]
    assert bare.final["yaw"]["rms"] > 20 * filter_sigma_final(bare.summary)["phi_U"]
    with pytest.raises(ValueError, match="filter.specific_force: the lever-arm compensation"):
        ac.compare(["two-position"], runs=2, time_s=60.0, base=str(p))


def test_cli_compare_refuses_a_bad_base_file(tmp_path, capsys):
    p = tmp_path / "base.toml"
    p.write_text(BASE.replace("[2.0, 3.0, 1.0]", "[2.0, -3.0, 1.0]"))
    rc = parser.main(
        [
            "compare",
            "--schemes",
            "two-position",
            "--runs",
            "2",
            "--time",
            "60",
            "--base",
            str(p),
            "--specific-force",
            "measured",
            "--out",
            str(tmp_path / "out"),
            "--no-cache",
            "--devices",
            "1",
        ]
    )
    assert rc == 2
    assert "sway.amplitude_deg[1] (roll): must be >= 0, got -3" in capsys.readouterr().err
