"""Join the output folders of a study split over processes (``run_range``) into the single study."""

import json
from pathlib import Path

import numpy as np

from .. import filter as kf
from ..io import output_sets, scheme_files
from . import outputs, statistics
from .compare import Study
from .scheme_runs import StudyResult, final_figures

#: Settings that may differ between the parts: they change no run.
FREE_SETTINGS = ("noise_limit_yaw_sigma_arcsec", "chunk_size", "devices", "merged_from", "missing_runs")


def _schemes_of(d, summary) -> dict:
    """Name -> the scheme's TOML layout (its content: segments, angles, durations, ramps) of one part."""
    try:
        return {name: entry["scheme"] for name, entry in summary["schemes"].items()}
    except (KeyError, TypeError, AttributeError):
        raise ValueError(f"merge: {str(d / 'summary.json')!r} is not an aligncore compare summary (no schemes)") from None


def merge_studies(dirs) -> Study:
    """The study whose parts were written to the folders ``dirs`` (bit for bit the unsplit one).

    Args:
        dirs: output folders of :func:`aligncore.compare` runs that differ only in ``run_range``
            (and in how they ran).

    Returns:
        The merged :class:`~aligncore.studies.compare.Study`; ValueError naming the folder when
        a part is unreadable, was run with other settings, or holds other schemes (a scheme is
        identified by its segments, not only by its name). A merged study is a part like any
        other. Runs of the study that no part holds are listed in ``settings["missing_runs"]``
        (``[start, stop)`` ranges; empty when the study is complete).

    Example:
        A 108-run study in two parts (run ids 0-99 and 100-107), joined, equals the unsplit one
        (chunks of 8 runs: one compilation for all three studies):

        >>> import tempfile
        >>> from pathlib import Path
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> opts = dict(runs=108, time_s=60.0, imu="ideal", execution=ac.Execution(chunk_size=8))
        >>> with tempfile.TemporaryDirectory() as d:
        ...     parts = [Path(d, "part0"), Path(d, "part1")]
        ...     for out, run_range in zip(parts, [(0, 100), (100, 108)]):
        ...         _ = ac.compare(["two-position"], run_range=run_range, out=out, figures=False, **opts)
        ...     study = ac.merge_studies(parts)
        >>> study.result("two-position").summary.count
        108
        >>> study.table() == ac.compare(["two-position"], **opts).table()
        True
    """
    parts = [Path(d) for d in dirs]
    if not parts:
        raise ValueError("merge: expected at least one output folder")
    summaries, curves = [], []
    for d in parts:
        f = d / "summary.json"
        try:
            output_sets.check(d, ("summary.json", "curves.npz"))
        except ValueError as e:
            c = d / "curves.npz"
            if c.is_file():  # name the damaged file itself, not only the folder's missing manifest
                try:
                    outputs.read_curves(c)
                except ValueError as bad:
                    raise ValueError(f"merge: {bad}; {e}") from None
            raise ValueError(f"merge: {e}") from None
        try:
            summaries.append(json.loads(f.read_text()))
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"merge: {str(f)!r}: cannot read ({e})") from None
        curves.append(outputs.read_curves(d / "curves.npz"))
    settings = dict(summaries[0]["settings"])
    for d, s in zip(parts[1:], summaries[1:]):
        a = {k: v for k, v in s["settings"].items() if k not in FREE_SETTINGS}
        b = {k: v for k, v in settings.items() if k not in FREE_SETTINGS}
        if a != b:
            diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            raise ValueError(f"merge: {str(d)!r} was run with other settings ({', '.join(diff)})")
    schemes = _schemes_of(parts[0], summaries[0])
    for d, s in zip(parts[1:], summaries[1:]):
        other = _schemes_of(d, s)
        if set(other) != set(schemes):
            raise ValueError(
                f"merge: {str(d)!r} holds the schemes {sorted(other)}, {str(parts[0])!r} holds {sorted(schemes)}: "
                "parts of one study hold the same schemes"
            )
        for name in schemes:
            if other[name] != schemes[name]:
                raise ValueError(
                    f"merge: scheme {name!r} of {str(d)!r} has other segments than in {str(parts[0])!r}: "
                    "they are two different schemes under one name"
                )
    sources = []
    for d, s in zip(parts, summaries):
        sources += s["settings"].get("merged_from") or [str(d)]
    settings.pop("noise_limit_yaw_sigma_arcsec", None)
    settings.update(chunk_size=None, devices=None, merged_from=sources)
    results = []
    for name, layout in schemes.items():
        stats = statistics.merge([c[name] for c in curves])
        results.append(StudyResult(scheme_files.from_dict(layout), stats, statistics.summarize(stats), final_figures(stats)))
    have = set(np.asarray(results[0].stats.final_ids).tolist())
    missing = outputs.run_ranges(sorted(set(range(int(settings["runs"]))) - have))
    settings["missing_runs"] = missing
    states = settings["filter"]["states"]
    fcfg = kf.FilterConfig(
        gyro_sf_axes="".join(n[-1] for n in states if n.startswith("dkg_")),
        gyro_misalignment=any(n.startswith("gmis") for n in states),
    )
    return Study(tuple(results), settings, fcfg)
