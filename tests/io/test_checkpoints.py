"""An interrupted compare keeps its finished blocks and earlier results; --resume then equals
an uninterrupted run bit for bit. The interruption is real: SIGINT to a running process."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from support import run_cli, run_main

from aligncore import cli

ARGS = ["compare", "--runs", "300", "--time", "300", "--schemes", "static", "--chunk", "100", "--no-figures"]


@pytest.mark.slow
def test_interrupted_compare_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch, capsys):
    # the interrupted run is a process of its own; the others run here through the entry point's main
    monkeypatch.chdir(tmp_path)
    assert cli.main(ARGS + ["--out", "full"]) == 0, capsys.readouterr().err

    part = tmp_path / "part"
    part.mkdir()
    (part / "summary.json").write_text("an earlier result\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "aligncore.cli", *ARGS, "--out", "part"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = part / ".partial" / "0" / "block_0.npz"
    t0 = time.time()
    while not first.exists() and time.time() - t0 < 300 and proc.poll() is None:
        time.sleep(0.02)
    assert first.exists(), proc.communicate()[1]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "run again with --resume" in err and "Traceback" not in err
    assert (part / "summary.json").read_text() == "an earlier result\n"
    done = sorted(p.name for p in (part / ".partial" / "0").iterdir())
    assert 1 <= len(done) < 3 and all(n.endswith(".npz") for n in done)

    code, _, err = run_main(cli.main, ARGS + ["--out", "part", "--resume", "--seed", "1"], capsys)
    assert code == 2 and "resume: the interrupted study was run with other settings (seed)" in err

    code, _, err = run_main(cli.main, ARGS + ["--out", "part", "--resume"], capsys)
    assert code == 0 and "resumed" in err, err
    a = json.loads((tmp_path / "full" / "summary.json").read_text())
    b = json.loads((part / "summary.json").read_text())
    assert a["schemes"] == b["schemes"]
    za, zb = np.load(tmp_path / "full" / "curves.npz"), np.load(part / "curves.npz")
    assert sorted(za.files) == sorted(zb.files)
    for k in za.files:
        np.testing.assert_array_equal(za[k], zb[k], err_msg=k)
    assert not (part / ".partial").exists()


@pytest.mark.slow
def test_same_seed_gives_an_identical_summary(tmp_path):
    args = ["compare", "--runs", "24", "--time", "60", "--schemes", "static", "--no-figures"]
    for out in ("a", "b"):
        assert run_cli(args + ["--out", out], tmp_path).returncode == 0
    assert (tmp_path / "a" / "summary.json").read_bytes() == (tmp_path / "b" / "summary.json").read_bytes()
    assert (
        run_cli(
            ["compare", "--resume", "--out", "a", "--runs", "24", "--time", "60", "--schemes", "static"], tmp_path
        ).stderr.count("holds no interrupted study")
        == 1
    )


@pytest.mark.slow
@pytest.mark.parametrize("content", [b"", b"garbage, not a zip file", None])
def test_a_corrupt_checkpoint_is_named_with_what_to_do(tmp_path, content):
    """An empty, garbage or truncated block file: --resume names the file and says what to do."""
    import aligncore as ac

    def stop_after_first_block(p):
        if p.done >= 100:
            raise KeyboardInterrupt

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        ac.compare(
            ["static"],
            runs=200,
            time_s=60.0,
            execution=ac.Execution(100),
            out=out,
            figures=False,
            progress=stop_after_first_block,
        )
    block = out / ".partial" / "0" / "block_0.npz"
    good = block.read_bytes()
    block.write_bytes(good[: len(good) // 2] if content is None else content)
    with pytest.raises(ValueError, match=r"resume: checkpoint '.*block_0\.npz' is unreadable .*delete that file") as e:
        ac.compare(["static"], runs=200, time_s=60.0, execution=ac.Execution(100), out=out, figures=False, resume=True)
    assert "\n" not in str(e.value)
    block.unlink()  # what the message says to do: the block is recomputed, the study finishes
    study = ac.compare(["static"], runs=200, time_s=60.0, execution=ac.Execution(100), out=out, figures=False, resume=True)
    assert study.result("static").summary.count == 200 and not (out / ".partial").exists()


def test_resume_after_an_interrupt_in_the_final_write_gives_the_same_bytes(tmp_path, monkeypatch):
    """Issue 39: every block checkpointed, Ctrl-C while the results are written; --resume has nothing left to
    run ('range() arg 3 must not be zero' before) and writes the files byte-identical to an uninterrupted run."""
    import aligncore as ac
    from aligncore.studies import outputs

    opts = dict(runs=8, time_s=60.0, imu="ideal", figures=False)
    ac.compare(["static"], out=tmp_path / "full", **opts)
    write_text = outputs.atomic_write_text

    def interrupted(path, text):
        if path.name == "summary.json":
            raise KeyboardInterrupt
        write_text(path, text)

    monkeypatch.setattr(outputs, "atomic_write_text", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ac.compare(["static"], out=tmp_path / "part", **opts)
    monkeypatch.setattr(outputs, "atomic_write_text", write_text)
    part = tmp_path / "part"
    assert (part / ".partial" / "0" / "block_0.npz").exists() and not (part / "manifest.json").exists()
    seen = []
    study = ac.compare(["static"], out=part, resume=True, progress=seen.append, **opts)
    assert study.result("static").summary.count == 8 and seen[0].resumed == 8
    for name in ("summary.json", "curves.npz", "manifest.json"):
        assert (part / name).read_bytes() == (tmp_path / "full" / name).read_bytes(), name
    assert not (part / ".partial").exists()


def test_a_resume_with_the_other_model_rate_is_refused(tmp_path):
    """The per-run filter's two model rates give runs that differ (about 4e-5 of sigma): a resume must not mix them."""
    import aligncore as ac
    from aligncore import filter as kf
    from aligncore.io import checkpoints
    from aligncore.studies import outputs

    def plan(model_rate):
        cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", model_rate=model_rate), time_s=60.0)
        spec = ac.load_imu("paper")
        return outputs.settings_dict(spec, ac.physics.earth.site(), kf.make_tuning(spec), cfg, 10, 0, None, 1, "paper")

    sample, step = plan("sample"), plan("step")
    assert "model_rate" not in sample["filter"] and step["filter"]["model_rate"] == "step"  # the default's summary keeps its keys
    checkpoints.start(tmp_path, sample, resume=False)
    with pytest.raises(ValueError, match=r"resume: the interrupted study was run with other settings \(filter\)"):
        checkpoints.start(tmp_path, step, resume=True)
    assert checkpoints.start(tmp_path, sample, resume=True) == tmp_path / checkpoints.PARTIAL
