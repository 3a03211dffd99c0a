"""aligncore._base.arrays: host values become JAX arrays without a compiled program."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore._base.arrays import host_array

TRACE_EVENT = "/jax/core/compile/jaxpr_trace_duration"  # one per program JAX builds, cached on disk or not


def _programs_built(fn):
    """(fn(), programs JAX traced while it ran)."""
    events = []

    def listener(event, duration_s, **kw):
        if event == TRACE_EVENT:
            events.append(kw.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        out = fn()
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    return out, events


@pytest.mark.parametrize(
    "value, dtype, want",
    [
        ([[1, 2, 3]] * 7, None, np.float64),  # a shape no other test uses: jnp.asarray would build a program for it
        (np.arange(11.0), "float32", np.float32),
        (np.arange(13), np.uint32, np.uint32),
        (True, bool, np.bool_),
        (0.1, None, np.float64),
    ],
)
def test_host_values_become_arrays_of_the_dtype_without_a_program(value, dtype, want):
    out, built = _programs_built(lambda: host_array(value, dtype))
    assert built == []
    assert out.dtype == want
    np.testing.assert_array_equal(np.asarray(out), np.asarray(value, dtype=want))


def test_jnp_asarray_builds_a_program_for_the_same_values():
    """The case the module exists for: the test above would fail with plain jnp.asarray."""
    _, built = _programs_built(lambda: jnp.asarray([[4.0, 5.0]] * 17))
    assert built


def test_float32_rounds_as_numpy_does():
    x = np.array([0.1, 1 / 3, 2.0**-30 + 1.0])
    np.testing.assert_array_equal(np.asarray(host_array(x, "float32")), x.astype(np.float32))


def test_jax_arrays_and_tracers_pass_through_jnp():
    x = jnp.arange(3.0)
    np.testing.assert_array_equal(host_array(x), x)
    assert float(jax.jit(lambda y: host_array(y, "float32").sum())(x)) == 3.0
    assert jax.grad(lambda y: host_array(y).sum())(1.5) == 1.0


def test_a_study_setup_builds_two_programs_and_leaves_matplotlib_unimported():
    """In a new process: a setup outside jit builds two programs (not one per operation);
    compare's modules import no matplotlib."""
    script = (
        "import sys, jax\n"
        "import aligncore\n"
        "aligncore.enable_x64()\n"
        "import aligncore.studies.compare, aligncore.cli.__main__\n"
        "from aligncore import filter as kf\n"
        "from aligncore.physics import scheme, sensor_errors\n"
        "built = []\n"
        "jax.monitoring.register_event_duration_secs_listener("
        f"lambda e, d, **kw: built.append(kw.get('fun_name')) if e == {TRACE_EVENT!r} else None)\n"
        "for name in ('two-position', 'three-position'):\n"
        "    kf.make_setup(scheme.preset(name, 600.0), sensor_errors.preset('paper'))\n"
        "print(sorted(built), 'matplotlib' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[-2] == "['euler_to_dcm', 'radians'] False"
