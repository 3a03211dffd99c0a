"""Issue 38 item 5: ``aligncore.filter`` exports what a user of the filter needs, its modules the rest.

The package's ``__all__`` is pinned here: a name added to it or dropped from it is a change of the public
API and is made here on purpose (and in the CHANGELOG). The internals (the scan's fused algebra, the state
layout's helpers) stay reachable through their modules (``kf.kalman.velocity_joseph``).
"""

import types

from aligncore import filter as kf

CURATED = [
    "FilterConfig",
    "TWELVE_STATE",
    "THIRTEEN_STATE",
    "FilterTuning",
    "make_tuning",
    "PAPER_INITIAL_ATTITUDE_ERROR_DEG",
    "DEFAULT_INITIAL_VELOCITY_SIGMA_MPS",
    "DEFAULT_VELOCITY_NOISE_MPS",
    "RunConfig",
    "AlignSetup",
    "make_setup",
    "n_states",
    "state_names",
    "align",
    "run",
    "measurements",
    "coarse_start",
    "Result",
    "Record",
    "Health",
    "FilterFailure",
    "nominal_covariance",
    "Covariance",
    "coarse_align",
    "CoarseAlignment",
    "DEFAULT_COARSE_WINDOW_S",
    "align_recorded",
    "align_increments",
    "LogResult",
    "align_recorded_auto",
    "AutoTuning",
    "assess",
    "Verdict",
]
MODULES = [
    "auto_tuning",
    "coarse",
    "config",
    "innovations",
    "ins",
    "kalman",
    "model",
    "recorded",
    "riccati",
    "runs",
    "states",
    "still_base",
]


def test_the_package_exports_the_curated_names_and_nothing_else():
    assert len(kf.__all__) == len(set(kf.__all__))
    assert sorted(kf.__all__) == sorted(CURATED)
    public = {n for n in vars(kf) if not n.startswith("_")}
    assert public == set(CURATED) | set(MODULES)  # no internal re-exported beside the curated names


def test_every_exported_name_is_its_modules_object():
    for name in kf.__all__:
        obj = getattr(kf, name)
        homes = [m for m in MODULES if getattr(getattr(kf, m), name, None) is obj]
        assert homes, f"aligncore.filter.{name} is no module's {name}"


def test_the_internals_live_in_their_modules():
    assert all(isinstance(getattr(kf, m), types.ModuleType) for m in MODULES)
    for module, name in (
        ("kalman", "velocity_joseph"),
        ("kalman", "cholesky_unrolled"),
        ("kalman", "accumulate_rows"),
        ("states", "layout"),
        ("config", "steps"),
        ("coarse", "noise_limit_rad"),
        ("ins", "Ins"),
    ):
        assert callable(getattr(getattr(kf, module), name))
        assert not hasattr(kf, name)
