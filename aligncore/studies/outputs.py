"""The files of a scheme comparison: summary.json, curves.npz (exact, mergeable statistics) and figures."""

import io
import os
import zipfile
from pathlib import Path

import numpy as np

from .. import filter as kf
from .. import units
from .._base.validate import shown
from ..io import imu_files, json_files, output_sets, scheme_files
from ..io.atomic import atomic_write_bytes, atomic_write_text
from ..physics import earth, sensor_errors
from . import consistency, plots, statistics
from .closed_forms import noise_limit_arcsec


def settings_dict(spec, site, tuning: kf.FilterTuning, cfg: kf.RunConfig, runs, seed, chunk_size, n_devices, imu_name):
    """A study's settings as the JSON-ready dict of summary.json, in edge units (IMU, site, filter, rates, runs, seed)."""
    f = cfg.filter
    settings = {
        "imu": imu_name,
        "imu_spec": imu_files.spec_to_dict(spec),
        "site": {
            "latitude_deg": units.rad_to_deg(float(site.lat_rad)),
            "longitude_deg": units.rad_to_deg(float(site.lon_rad)),
            "height_m": float(site.height_m),
        },
        "filter": {
            "states": kf.state_names(f),
            "update_hz": f.update_hz,
            "closed_loop": f.closed_loop,
            "covariance": f.covariance,
            "specific_force": f.specific_force,
            "consider": f.consider,
            "initial_attitude_sigma_deg": units.rad_to_deg(np.asarray(tuning.initial_attitude_sigma_rad)).tolist(),
            "initial_velocity_sigma_mps": np.asarray(tuning.initial_velocity_sigma_mps).tolist(),
            "velocity_noise_mps": np.asarray(tuning.velocity_noise_mps).tolist(),
            "filter_imu_spec": imu_files.spec_to_dict(tuning.spec),
        },
        "initial_attitude_error_deg": list(kf.PAPER_INITIAL_ATTITUDE_ERROR_DEG),
        "sample_rate_hz": cfg.fs_hz,
        "record_rate_hz": cfg.record_hz,
        "noise": cfg.noise,
        "measurement_noise": cfg.measurement_noise,
        "alignment_time_s": cfg.n_samples / cfg.fs_hz,
        "runs": runs,
        "seed": seed,
        "chunk_size": chunk_size,
        "devices": n_devices,
    }
    if f.model_rate != "sample":  # a summary without it ran "sample" (the default until 2026-12-24): a resume must not mix them
        settings["filter"]["model_rate"] = f.model_rate
    return settings


def run_ranges(ids) -> list:
    """Run ids as sorted ``[start, stop)`` ranges: ``[[0, 100], [200, 300]]``."""
    ids = np.unique(np.asarray(ids, dtype=np.int64))
    if ids.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(ids) != 1) + 1
    return [[int(g[0]), int(g[-1]) + 1] for g in np.split(ids, cuts)]


def summary_json(results, settings, noise_limit_arcsec) -> str:
    """The text of summary.json: per scheme its runs, final figures (arcsec), consistency and health, plus ``settings``.

    ``noise_limit_arcsec`` is the gyrocompassing noise limit each scheme's final yaw sigma is
    compared with.
    """
    schemes = {}
    for r in results:
        schemes[r.scheme.name] = {
            "runs": r.summary.count,
            "seed": settings["seed"],
            "run_ids": run_ranges(r.stats.final_ids),
            "final_arcsec": r.final,
            "filter_sigma_final_arcsec": filter_sigma_final(r.summary),
            "scheme": scheme_files.to_dict(r.scheme),
            "distance_from_noise_limit_arcsec": r.final["yaw"]["std"] - noise_limit_arcsec,
            "consistency": consistency.report(r.summary),
            "covariance_health": consistency.health_report(r.stats.health),
        }
    return json_files.dumps({"schemes": schemes, "settings": settings}, indent=2, sort_keys=False) + "\n"


def curves_npz(results) -> bytes:
    """Time histories and the exact block partials of every scheme (for merging)."""
    arrays = {}
    for i, r in enumerate(results):
        p = f"s{i}_"
        arrays[p + "name"] = np.asarray(r.scheme.name)
        for f in statistics.FIELDS:
            arrays.update(
                {p + f"mean_{f}": r.summary.mean[f], p + f"std_{f}": r.summary.std[f], p + f"rms_{f}": r.summary.rms[f]}
            )
        arrays.update(r.stats.to_npz(p))
        arrays[p + "filter_sigma"] = r.summary.filter_sigma
    return npz_bytes(arrays)


def npz_bytes(arrays: dict) -> bytes:
    """``np.savez`` of ``arrays`` with fixed zip time stamps: the same arrays give the same bytes.

    ``np.savez`` stamps each member with the time of writing, so a resumed study's curves.npz
    would differ from an uninterrupted one's in its bytes, not its numbers.
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as z:
        for name, value in arrays.items():
            with z.open(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    return buf.getvalue()


def read_curves(path):
    """Stats per scheme name from a curves.npz written by :func:`curves_npz`."""
    path = Path(path)
    try:
        z = np.load(path)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:  # truncated: "File is not a zip file"
        raise ValueError(f"curves file {str(path)!r}: cannot read ({e})") from None
    out = {}
    i = 0
    while f"s{i}_name" in z:
        try:
            out[str(z[f"s{i}_name"])] = statistics.Stats.from_npz(z, f"s{i}_")
        except KeyError as e:
            raise ValueError(
                f"curves file {str(path)!r}: missing array {e} (not written by this version of aligncore?)"
            ) from None
        i += 1
    if not out:
        raise ValueError(f"curves file {str(path)!r}: holds no scheme")
    return out


#: How long a save waits for another process that holds its folder, s.
SAVE_WAIT_S = 30.0


def write_outputs(out_dir: Path, results, settings, fcfg, figures=True):
    """summary.json, curves.npz and the figures into the existing ``out_dir`` as one set.

    Atomically per file, and ``manifest.json`` last (:func:`aligncore.io.output_sets.writing`);
    the caller holds the folder's lock.
    """
    lim = noise_limit_arcsec(
        sensor_errors.make_spec(**{k: v for k, v in settings["imu_spec"].items() if k != "fixed"}),
        earth.site(settings["site"]["latitude_deg"], settings["site"]["longitude_deg"], settings["site"]["height_m"]),
        settings["alignment_time_s"],
    )
    settings = dict(settings, noise_limit_yaw_sigma_arcsec=lim)
    text = summary_json(results, settings, lim)
    curves = curves_npz(results)
    with output_sets.writing(out_dir) as written:
        atomic_write_bytes(out_dir / "curves.npz", curves)
        written.append("curves.npz")
        if figures:
            written += plots.comparison_figures(out_dir, [r.scheme for r in results], [r.summary for r in results], fcfg)
        atomic_write_text(out_dir / "summary.json", text)
        written.insert(0, "summary.json")
    return written


def check_out_dir(path) -> Path:
    """``path`` as a Path, checked before any work: a folder that exists or can be made, and written to.

    ValueError naming ``out`` if the path is empty (an unset shell variable: the study would land in
    the current folder) or not a path, exists and is not a directory, is a symbolic link to nothing,
    lies under a file, has a name or a length the file system refuses, or is not writable (the
    nearest existing folder, for one still to be made).
    """
    if isinstance(path, (str, bytes)) and not path.strip():
        raise ValueError(f"out: an empty path ({path!r}; an unset shell variable?): give the output folder")
    try:
        p = Path(os.fsdecode(path) if isinstance(path, bytes) else path)
    except TypeError:
        raise ValueError(f"out: expected a folder path (str or os.PathLike), got {type(path).__name__} {shown(path)}") from None
    try:
        return _check_out_dir(p)
    except OSError as e:  # ENAMETOOLONG, ELOOP, EACCES on a parent: the OS's word, named with the option
        raise ValueError(f"out: {shown(str(p))}: {e.strerror or e}") from None


def _name_limits(folder: Path) -> tuple:
    try:
        return os.pathconf(folder, "PC_NAME_MAX"), os.pathconf(folder, "PC_PATH_MAX")
    except (AttributeError, OSError, ValueError):
        return 255, 4096


def _check_out_dir(p: Path) -> Path:
    if p.is_symlink() and not p.exists():
        raise ValueError(f"out: {shown(str(p))} is a symbolic link to {shown(os.readlink(p))}, which does not exist")
    if p.exists() and not p.is_dir():
        raise ValueError(f"out: {shown(str(p))} exists and is not a directory")
    q = p
    while not q.exists():
        if q.is_symlink():
            raise ValueError(
                f"out: {shown(str(p))} lies under {shown(str(q))}, a symbolic link to {shown(os.readlink(q))}, "
                "which does not exist"
            )
        q = q.parent
    if not q.is_dir():
        raise ValueError(f"out: {shown(str(p))} lies under {shown(str(q))}, which is a file, not a directory")
    name_max, path_max = _name_limits(q)
    long = next((part for part in p.parts if len(os.fsencode(part)) > name_max), None)
    if long is not None:
        raise ValueError(
            f"out: {shown(str(p))}: the name {shown(long)} has {len(os.fsencode(long))} bytes, more than the "
            f"file system's {name_max}"
        )
    full = len(os.fsencode(os.path.abspath(p)))
    if full >= path_max:
        raise ValueError(f"out: {shown(str(p))}: the path has {full} bytes, more than the file system's {path_max - 1}")
    if not os.access(q, os.W_OK | os.X_OK):
        raise ValueError(
            f"out: {shown(str(q))} is not writable"
            + ("" if q == p else f" (the output folder {shown(str(p))} would be made in it)")
        )
    return p


def filter_sigma_final(summary: statistics.Summary) -> dict:
    """The filter's final sigma of phi_E, phi_N, phi_U (arcsec) of ``summary``."""
    s = units.rad_to_arcsec(summary.filter_sigma[-1])
    return {"phi_E": float(s[0]), "phi_N": float(s[1]), "phi_U": float(s[2])}
