"""`aligncore single-errors`: the paper's Section 3.1 through the command line."""

import pytest
from support import run_main

from aligncore import cli


def _main(args, capsys):
    return run_main(cli.main, args, capsys)


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--case", "no such term"], "case: 'no such term' matches none of: x-gyro bias 0.01 deg/h;"),
        (
            ["--schemes", "two-position,four-position"],
            "scheme: must be one of static, two-position, three-position, rotation; got 'four-position'",
        ),
        (["--lat", "90"], "--lat: must be < 90, got 90"),
    ],
)
def test_bad_options_exit_2_naming_the_value(args, msg, capsys):
    code, out, err = _main(["single-errors", *args], capsys)
    assert code == 2 and out == ""
    assert err.startswith("aligncore single-errors: error: ") and msg in err


@pytest.mark.slow  # a minute on 2 cores: one free run and two filters over 600 s at 100 Hz
def test_the_z_gyro_scale_factor_alone_on_two_position(capsys):
    """docs/results.md's Section 3.1 figure: the 13-state filter leaves -9.1" of azimuth from the 30 ppm z-gyro
    scale factor on the two-position scheme; free strapdown keeps the one 180 deg turn's jump, 30e-6 pi rad.
    """
    code, out, err = _main(["single-errors", "--case", "z-gyro scale", "--schemes", "two-position"], capsys)
    assert code == 0, err
    head, rule, row = out.strip().splitlines()
    assert "13-state phi E/N/U" in head and set(rule) == {"-"}
    assert row.startswith("z-gyro scale factor 30 ppm") and "two-position" in row
    numbers = [float(x) for x in row.split("two-position")[1].split()]
    free_e, free_n, free_u, free_ptp, f12_e, f12_n, f12_u, f13_e, f13_n, f13_u, sigma13_u = numbers
    assert f13_u == pytest.approx(-9.1, abs=0.15)
    assert abs(f13_e) < 0.5 and abs(f13_n) < 0.5  # the level is not what a z scale factor moves
    assert abs(free_u) == pytest.approx(30e-6 * 180 * 3600, abs=0.3)  # 19.44": the closed form of one turn
    assert free_ptp >= abs(free_u)
    assert sigma13_u > 0
