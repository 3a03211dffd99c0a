"""Join the output folders of a study split over processes (``run_range``) into the single study."""

import json
from pathlib import Path

from .. import filter as kf
from ..io import scheme_files
from . import outputs, statistics
from .compare import Study
from .comparison import StudyResult, final_figures

#: Settings that may differ between the parts: they change no run.
FREE_SETTINGS = ("noise_limit_yaw_sigma_arcsec", "chunk_size", "devices")


def merge_studies(dirs) -> Study:
    """The study whose parts were written to the folders ``dirs`` (bit for bit the unsplit one).

    Args:
        dirs: output folders of :func:`aligncore.compare` runs that differ only in ``run_range``
            (and in how they ran).

    Returns:
        The merged :class:`~aligncore.studies.compare.Study`; ValueError naming the folder when
        a part is unreadable or was run with other settings.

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
    settings.pop("noise_limit_yaw_sigma_arcsec", None)
    settings.update(chunk_size=None, devices=None, merged_from=[str(d) for d in parts])
    results = []
    for name, entry in summaries[0]["schemes"].items():
        stats = statistics.merge([c[name] for c in curves])
        results.append(StudyResult(scheme_files.from_dict(entry["scheme"]), stats, statistics.summarize(stats), final_figures(stats)))
    states = settings["filter"]["states"]
    fcfg = kf.FilterConfig(gyro_sf_axes="".join(n[-1] for n in states if n.startswith("dkg_")),
                           gyro_misalignment=any(n.startswith("gmis") for n in states))
    return Study(tuple(results), settings, fcfg)
