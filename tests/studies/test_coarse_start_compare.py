"""compare with a coarse start (``coarse_window_s``; ``--start coarse[:WINDOW_S]``) and its bad input."""

import json

import numpy as np
import pytest

import aligncore as ac
from aligncore.cli import parser
from aligncore.cli.args import CliError
from aligncore.cli.commands import start_window
from aligncore.studies.outputs import filter_sigma_final


@pytest.mark.slow
def test_compare_with_a_coarse_start_counts_the_window(tmp_path):
    """8 runs of the rotation scheme, 60 s with a 20 s coarse window: records from 21 s, heading within the filter's sigma."""
    study = ac.compare(["rotation"], runs=8, time_s=60.0, coarse_window_s=20.0, out=tmp_path / "out", figures=False)
    r = study.result("rotation")
    assert np.asarray(r.stats.t_s)[0] == 21.0 and np.asarray(r.stats.t_s)[-1] == 60.0
    assert study.settings["start"] == {"mode": "coarse", "coarse_method": "inertial", "coarse_window_s": 20.0}
    assert study.settings["alignment_time_s"] == 60.0
    sigma = filter_sigma_final(r.summary)["phi_U"]
    assert r.final["yaw"]["rms"] < 3 * sigma
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["settings"]["start"]["coarse_window_s"] == 20.0
    drawn = ac.compare(["rotation"], runs=8, time_s=60.0)
    assert "start" not in drawn.settings


@pytest.mark.parametrize("text, value", [("drawn", None), ("coarse", 60.0), ("coarse:30", 30.0), (" coarse:12.5 ", 12.5)])
def test_start_option_values(text, value):
    assert start_window(text) == value


@pytest.mark.parametrize(
    "text, message",
    [
        ("warm", r"start: expected drawn, coarse or coarse:WINDOW_S, got 'warm'"),
        ("coarse:abc", r"start: the coarse window must be a number of seconds \(coarse:60\), got 'coarse:abc'"),
        ("coarse:-3", r"start: the coarse window must be a finite number of seconds > 0, got 'coarse:-3'"),
        ("coarse:nan", r"start: the coarse window must be a finite number of seconds > 0, got 'coarse:nan'"),
        ("drawn:5", r"start: expected drawn, coarse or coarse:WINDOW_S, got 'drawn:5'"),
    ],
)
def test_bad_start_options(text, message):
    with pytest.raises(CliError, match=message):
        start_window(text)


@pytest.mark.parametrize(
    "start, message",
    [
        ("coarse:700", "--start: the coarse window must be shorter than the run (600 s), got 700 (--start coarse:700)"),
        (
            "coarse:60.5",
            "--start: 60.5 s must be a whole number of records of 1 s, shorter than the run (600 s) (--start coarse:60.5)",
        ),
    ],
)
def test_cli_names_the_start_option(tmp_path, capsys, start, message):
    rc = parser.main(
        [
            "compare",
            "--schemes",
            "rotation",
            "--runs",
            "2",
            "--start",
            start,
            "--out",
            str(tmp_path / "out"),
            "--no-cache",
            "--devices",
            "1",
        ]
    )
    assert rc == 2
    assert capsys.readouterr().err == f"aligncore compare: error: {message}\n"
    assert not (tmp_path / "out").exists()
