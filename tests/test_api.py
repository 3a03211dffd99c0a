"""The public API is what the README documents: __all__ pinned to its tables, and usable as shown."""

import re
from pathlib import Path

import pytest

import aligncore as ac
import optimize

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _documented(heading_cell):
    """Backticked names in the first column of the README table whose header starts with ``heading_cell``."""
    lines = README.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {heading_cell} |"))
    names = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        names += re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", line.split("|")[1])
    return names


def test_aligncore_all_is_what_the_readme_documents():
    documented = _documented("name")
    assert len(documented) == len(set(documented))
    assert sorted(documented) == sorted(ac.__all__)
    assert all(hasattr(ac, n) for n in ac.__all__)


def test_optimize_all_is_what_the_readme_documents():
    documented = _documented("`optimize` name")
    assert sorted(documented) == sorted(optimize.__all__)
    assert all(hasattr(optimize, n) for n in optimize.__all__)


def test_public_types_refuse_bad_values():
    import pytest

    for build, msg in (
        (lambda: ac.Dwell(-5.0), "duration_s: must be > 0, got -5"),
        (lambda: ac.Rotate("z", 0.0, 10.0), "angle_rad: a rotation needs a non-zero angle"),
        (lambda: ac.Scheme("s", []), "segments: scheme 's' has no segments"),
        (lambda: ac.RunConfig(time_s=float("nan")), "time_s: must be finite"),
        (lambda: ac.FilterConfig(update_hz=-1.0), "filter.update_hz: must be > 0"),
        (lambda: ac.Execution(chunk_size=2.5), "chunk_size: must be a whole number >= 1"),
    ):
        with pytest.raises(ValueError, match=re.escape(msg)):
            build()


def test_compare_in_a_few_lines(tmp_path):
    seen = []
    study = ac.compare(["two-position", "static"], imu="paper", runs=8, time_s=60.0, progress=seen.append)
    assert [r.scheme.name for r in study.results] == ["two-position", "static"]
    assert "two-position" in study.table() and "static" in study.table()
    assert [(p.scheme, p.done) for p in seen] == [("two-position", 0), ("two-position", 8), ("static", 0), ("static", 8)]
    assert seen[1].runs_per_s > 0 and seen[1].remaining_s == 0
    written = study.save(tmp_path / "out", figures=False)
    assert written == ["summary.json", "curves.npz", "manifest.json"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["curves.npz", "manifest.json", "summary.json"]


def test_an_ideal_imu_has_a_full_state_nees_over_the_states_it_has(tmp_path):
    """The ideal IMU has no sensor errors (zero P0 of 7 states): the NEES counts the other 6, finite, strict JSON."""
    import json

    study = ac.compare(["two-position"], imu="ideal", runs=8, time_s=60.0, out=tmp_path / "out", figures=False)
    text = (tmp_path / "out" / "summary.json").read_text()
    data = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"non-strict JSON: {c}")))
    assert "non_finite_values" not in data
    nees = data["schemes"]["two-position"]["consistency"]["full-state NEES"]
    assert nees["dof"] == 6 and 0 < nees["mean_final"] < 100
    assert "full-state NEES" in study.table()


def test_a_study_whose_figures_are_not_finite_is_refused():
    from aligncore.studies import scheme_runs

    r = ac.compare(["two-position"], imu="paper", runs=8, time_s=60.0).result("two-position")
    bad = r._replace(final={**r.final, "yaw": {**r.final["yaw"], "rms": float("nan")}})
    with pytest.raises(
        ValueError, match=r"scheme 'two-position': the final yaw error rms is nan over 8 runs: the alignment diverged"
    ):
        scheme_runs.check_finite(bad)
    sigma = r.summary.filter_sigma.copy()
    sigma[-1, 2] = float("inf")
    with pytest.raises(ValueError, match=r"scheme 'two-position': the filter's final phi_U sigma is inf"):
        scheme_runs.check_finite(r._replace(summary=r.summary._replace(filter_sigma=sigma)))


@pytest.mark.slow
def test_every_module_imports_first_in_a_new_process():
    """``from aligncore.studies import statistics`` as a script's first import failed (a circular
    import through the package's lazy exports); each module is imported first in its own process.

    The processes fork from one that imported the third-party packages once and nothing of
    aligncore, so each still imports aligncore from nothing (one new interpreter per module took
    69 s of the slow tier, nearly all of it importing JAX again).
    """
    import pkgutil
    import subprocess
    import sys

    names = ["aligncore"] + [m.name for m in pkgutil.walk_packages(ac.__path__, "aligncore.")]
    script = (
        "import importlib, os, sys, traceback\n"
        "import jax, jax.numpy, jaxtyping, numpy, matplotlib.figure, matplotlib.backends.backend_agg\n"
        "assert not [m for m in sys.modules if m.split('.')[0] in ('aligncore', 'optimize')]\n"
        "bad = []\n"
        "for name in sys.argv[1:]:\n"
        "    pid = os.fork()\n"
        "    if pid == 0:\n"
        "        code = 0\n"
        "        try:\n"
        "            importlib.import_module(name)\n"
        "        except BaseException:\n"
        "            traceback.print_exc()\n"
        "            code = 1\n"
        "        sys.stdout.flush(); sys.stderr.flush()\n"
        "        os._exit(code)\n"
        "    if os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]):\n"
        "        bad.append(name)\n"
        "sys.exit(', '.join(bad) or None)"
    )
    r = subprocess.run([sys.executable, "-c", script, *names], capture_output=True, text=True)
    assert r.returncode == 0, f"modules that fail as the first import: {r.stderr[-3000:]}"
    assert len(names) > 40


def test_characterize_is_exported_and_usable_in_a_few_lines(tmp_path):
    """``ac.characterize``, in __all__ and the README table."""
    import numpy as np

    rng = np.random.default_rng(0)
    n, dt = 2000, 0.01
    dv = np.tile([0.0, 0.0, 9.79 * dt], (n, 1)) + 1e-5 * rng.standard_normal((n, 3))
    log = ac.ImuLog(np.arange(1, n + 1) * dt, 1e-6 * rng.standard_normal((n, 3)), dv, None, dt, 0.0)
    c = ac.characterize(log, base_spec="paper")
    assert isinstance(c, ac.Characterization) and c.sources["gyro_arw_dpsh"] == "measured"
    assert c.save(tmp_path / "c", figure=False) == ["imu.toml", "allan.json", "manifest.json"]
    assert ac.load_imu(str(tmp_path / "c" / "imu.toml")).gyro_bias_radps.shape == (3,)


def test_the_papers_table_2_is_shown_with_the_interval_of_a_sigma_from_its_10_samples():
    import numpy as np

    from aligncore.studies import scheme_runs

    lo, hi = scheme_runs.sigma_interval_of(1.0, scheme_runs.PAPER_TABLE_2_SAMPLES)
    assert (round(lo, 4), round(hi, 4)) == (0.6878, 1.8256)  # sqrt(9 / chi2(9) quantiles 19.023 and 2.700)
    rng = np.random.default_rng(0)  # the interval covers the true sigma in 95 % of 10-sample estimates
    s = np.std(rng.standard_normal((20000, 10)), axis=1, ddof=1)
    cover = np.mean((s * lo <= 1.0) & (1.0 <= s * hi))  # the interval scales with the estimate
    assert 0.94 < cover < 0.96


def test_the_version_is_the_installed_distributions():
    import importlib.metadata
    import tomllib

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert ac.__version__ == importlib.metadata.version("aligncore") == pyproject["project"]["version"]
    assert "__version__" not in ac.__all__  # not an API name of the README's tables


def test_compare_takes_a_site_tuple_and_numpy_integers():
    """Issue 39: a site as (lat deg, lon deg, height m), runs and seed as NumPy integers, as a user passes them."""
    import numpy as np

    study = ac.compare(["two-position"], imu="ideal", runs=np.int64(8), seed=np.int64(3), time_s=60.0, site=(30.0, 100.0, 50.0))
    assert study.result("two-position").summary.count == 8
    assert study.settings["runs"] == 8 and type(study.settings["runs"]) is int and study.settings["seed"] == 3
    assert study.settings["site"]["latitude_deg"] == pytest.approx(30.0) and study.settings["site"]["height_m"] == 50.0
