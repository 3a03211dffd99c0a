"""Studies over several processes: two local CPU processes (gloo) give one process's bits; failures end in bounded time."""

import json
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from aligncore import cli
from aligncore.studies import distributed
from aligncore.studies.statistics import BLOCK, BlockPartial

STUDY = ["compare", "--schemes", "two-position", "--time", "60", "--imu", "paper", "--no-figures", "--chunk", "104"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _launch(argv, outs, n=2, extra=None, timeout_s=60, only=None):
    """``n`` CLI processes of one study on this machine (or those of ``only``), one CPU device each; p writes into ``outs[p]``."""
    port = _free_port()
    procs = []
    for p in range(n) if only is None else only:
        args = [
            *argv,
            "--devices",
            "1",
            "--out",
            str(outs[p]),
            "--coordinator",
            f"127.0.0.1:{port}",
            "--num-processes",
            str(n),
            "--process-id",
            str(p),
            "--distributed-timeout",
            str(timeout_s),
            *((extra or {}).get(p, [])),
        ]
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "aligncore.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
        )
    return procs


def _finish(procs, timeout=300):
    out = []
    for pr in procs:
        stdout, stderr = pr.communicate(timeout=timeout)
        out.append((pr.returncode, stdout, stderr))
    return out


def _same_files(a, b, names=("summary.json", "curves.npz")):
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


@pytest.mark.slow  # process 1 compiles every program (JAX writes its cache from process 0 only; docs/distributed.md)
def test_two_processes_give_the_single_process_files_bit_for_bit(tmp_path):
    argv = [*STUDY, "--runs", "300"]
    procs = _launch(argv, [tmp_path / "p0", tmp_path / "p1"])
    assert cli.main([*argv, "--devices", "2", "--out", str(tmp_path / "one")]) == 0
    (rc0, out0, err0), (rc1, out1, err1) = _finish(procs)
    assert (rc0, rc1) == (0, 0), err0 + err1
    _same_files(tmp_path / "one", tmp_path / "p0")
    assert not (tmp_path / "p1").exists(), "only process 0 writes"
    assert "two-position" in out0 and "two-position" not in out1  # (gloo itself prints a line on connecting)


PROBE = """
import json, os, sys
from aligncore.studies import distributed
distributed.initialize(distributed.Cluster(sys.argv[1], 2, int(sys.argv[2])), timeout_s=30)
import jax
print(json.dumps([sorted(os.sched_getaffinity(0)), len(jax.local_devices())]))
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two cores")
def test_two_processes_on_one_host_split_its_cores_before_the_backend_starts():
    port = _free_port()
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", PROBE, f"127.0.0.1:{port}", str(p)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for p in range(2)
    ]
    results = _finish(procs, timeout=120)
    assert [r[0] for r in results] == [0, 0], results[0][2] + results[1][2]
    (cores0, dev0), (cores1, dev1) = (json.loads(r[1].strip().splitlines()[-1]) for r in results)
    assert not set(cores0) & set(cores1) and sorted(cores0 + cores1) == sorted(os.sched_getaffinity(0))
    assert cores0 < cores1 and dev0 == dev1 == 1


def test_processes_started_with_other_settings_exit_2_naming_the_setting(tmp_path):
    results = _finish(_launch([*STUDY, "--runs", "200"], [tmp_path / "p0", tmp_path / "p1"], extra={1: ["--seed", "3"]}))
    for rc, _, err in results:
        assert rc == 2, err
        assert "differ from process 0's in: seed" in err
    assert not (tmp_path / "p0").exists()


def test_an_unreachable_coordinator_exits_2_within_the_timeout(tmp_path):
    t0 = time.monotonic()
    [(rc, _, err)] = _finish(_launch([*STUDY, "--runs", "200"], [None, tmp_path / "p1"], timeout_s=3, only=[1]))
    assert rc == 2 and "coordinator: no coordinator answers at 127.0.0.1:" in err and "within 3 s" in err
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize(
    "argv, msg",
    [
        (
            ["--coordinator", "h:1", "--num-processes", "2", "--process-id", "2"],
            "process-id: must satisfy 0 <= process-id < num-processes (2), got 2",
        ),
        (["--coordinator", "h", "--num-processes", "2", "--process-id", "0"], "coordinator: expected HOST:PORT, got 'h'"),
        (
            ["--coordinator", "h:70000", "--num-processes", "2", "--process-id", "0"],
            "coordinator: the port must be a whole number in 1..65535",
        ),
        (
            ["--num-processes", "2", "--process-id", "1"],
            "coordinator: give --coordinator, --num-processes and --process-id together",
        ),
        (
            ["--coordinator", "h:1", "--num-processes", "two", "--process-id", "0"],
            "num-processes: expected a whole number, got 'two'",
        ),
        (["--distributed", "--distributed-timeout", "-1"], "distributed-timeout: must be > 0"),
    ],
)
def test_bad_distributed_options_exit_2_before_joining(tmp_path, capsys, argv, msg):
    out = tmp_path / "out"
    assert cli.main([*STUDY, "--runs", "200", "--out", str(out), *argv]) == 2
    captured = capsys.readouterr()
    assert msg in captured.err and len(captured.err.strip().splitlines()) == 1 and captured.out == ""
    assert not distributed.joined() and not out.exists()


def test_the_environment_names_the_cluster_and_its_bad_values():
    env = {distributed.ENV_COORDINATOR: "node7:4321", distributed.ENV_NUM_PROCESSES: "4", distributed.ENV_PROCESS_ID: "3"}
    assert distributed.cluster(environ=env) == distributed.Cluster("node7:4321", 4, 3)
    assert distributed.cluster(environ={}) == distributed.Cluster()  # left to JAX's detection (SLURM, Open MPI)
    with pytest.raises(ValueError, match="JAX_PROCESS_ID: must satisfy 0 <= JAX_PROCESS_ID < JAX_NUM_PROCESSES \\(4\\), got 4"):
        distributed.cluster(environ={**env, distributed.ENV_PROCESS_ID: "4"})
    with pytest.raises(ValueError, match="JAX_NUM_PROCESSES: must be a whole number >= 1, got '0'"):
        distributed.cluster(environ={**env, distributed.ENV_NUM_PROCESSES: "0"})


def test_blocks_pass_through_the_exchange_format_bit_for_bit():
    rng = np.random.default_rng(0)
    shape = {"phi": (7, 3), "euler": (7, 3), "error": (7, 13), "nees": (7, 3)}
    runs = {f: rng.standard_normal((BLOCK, *s)) for f, s in shape.items()}
    full = BlockPartial.of_runs(np.arange(BLOCK, 2 * BLOCK), runs)
    short = BlockPartial.of_runs(np.arange(5 * BLOCK, 5 * BLOCK + 37), {f: v[:37] for f, v in runs.items()})
    template = distributed.template_partial({f: np.zeros((1, *s)) for f, s in shape.items()})
    packed = distributed._pack({1: full, 5: short}, template, 3)
    back = distributed._unpack({k: v[None] for k, v in packed.items()})
    assert sorted(back) == [1, 5]
    for b, want in ((1, full), (5, short)):
        got = back[b]
        assert got.count == want.count and np.array_equal(got.ids, want.ids)
        for f in want.sum:
            for a, w in ((got.sum[f], want.sum[f]), (got.sumsq[f], want.sumsq[f]), (got.final[f], want.final[f])):
                assert a.tobytes() == w.tobytes()


@pytest.mark.slow
def test_a_killed_process_stops_the_other_and_a_resume_gives_the_same_bits(tmp_path):
    argv = [*STUDY, "--runs", "1000"]
    outs = [tmp_path / "p0", tmp_path / "p1"]
    procs = _launch(argv, outs)
    partial = outs[0] / ".partial" / "0"
    deadline = time.monotonic() + 240
    while len(list(partial.glob("block_*.npz"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    procs[1].kill()
    t_kill = time.monotonic()
    (rc0, _, err0), _ = _finish(procs)
    assert time.monotonic() - t_kill < 90, "the survivor stops within the heartbeat timeout"
    assert rc0 == 1 and "another process of the study stopped answering" in err0 and "--resume" in err0
    kept = sorted(partial.glob("block_*.npz"))
    assert 2 <= len(kept) < 10 and not (outs[0] / "summary.json").exists()
    results = _finish(_launch(argv, outs, extra={0: ["--resume"], 1: ["--resume"]}))
    assert [r[0] for r in results] == [0, 0], results[0][2] + results[1][2]
    assert "resumed)" in results[0][2]
    assert cli.main([*argv, "--devices", "2", "--out", str(tmp_path / "one")]) == 0
    _same_files(tmp_path / "one", outs[0])


def test_a_single_process_is_its_own_writer_and_checks_nothing():
    assert distributed.process_count() == 1 and distributed.is_writer() and not distributed.is_multiprocess()
    distributed.check_same({"seed": 0})
    assert os.environ.get(distributed.ENV_PROCESS_ID) is None


@pytest.mark.slow
def test_a_multi_start_design_shares_its_starts_over_two_processes(tmp_path):
    argv = [
        "optimize",
        "--from",
        "three-position",
        "--total-time",
        "120",
        "--iterations",
        "2",
        "--method",
        "adam",
        "--starts",
        "4",
    ]
    port = _free_port()
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "aligncore.cli",
                *argv,
                "--devices",
                "1",
                "--out",
                str(tmp_path / f"p{p}"),
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                "2",
                "--process-id",
                str(p),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for p in range(2)
    ]
    assert cli.main([*argv, "--devices", "1", "--out", str(tmp_path / "one")]) == 0
    (rc0, out0, err0), (rc1, out1, err1) = _finish(procs)
    assert (rc0, rc1) == (0, 0), err0 + err1
    one, two = (json.loads((tmp_path / d / "report.json").read_text()) for d in ("one", "p0"))
    assert not (tmp_path / "p1").exists() and "start  3:" in out0 and "start" not in out1
    assert [s["index"] for s in two["starts"]] == [0, 1, 2, 3]
    for a, b in zip(one["starts"], two["starts"]):  # the same starts, optimised in batches of 4 and of 2
        assert a["start"]["angles_deg"] == b["start"]["angles_deg"]
        assert b["best"]["objective_arcsec"] == pytest.approx(a["best"]["objective_arcsec"], rel=1e-9)
