import math

import jax
import numpy as np
import pytest

from aligncore import filter as kf
from aligncore.physics import sensor_errors as se
from aligncore.studies import montecarlo as mc
from aligncore.studies import statistics

PAPER = se.preset("paper")
from support import SHORT_SCHEME as SHORT  # noqa: E402

CFG = kf.RunConfig(time_s=30.0)


@pytest.fixture(scope="module")
def setup():
    return kf.make_setup(SHORT, PAPER)


@pytest.fixture(scope="module")
def reference(setup):
    return mc.simulate(setup, CFG, 120, seed=3, execution=mc.Execution(1000))


def _same(a, b):
    return all(
        np.array_equal(a.final[f], b.final[f])
        and np.array_equal(a.block_sum[f], b.block_sum[f])
        and np.array_equal(a.block_sumsq[f], b.block_sumsq[f])
        for f in statistics.FIELDS
    )


# (40, 1) is the chunk of the memory test below and (1000, 1) the reference: each program compiles once.
@pytest.mark.slow
@pytest.mark.parametrize("chunk,devices", [(1, 1), (40, 1), (1000, 2), (7, 2)])
def test_run_i_is_identical_for_any_chunk_size_and_device_count(setup, reference, chunk, devices):
    assert len(jax.devices()) >= 2
    other = mc.simulate(setup, CFG, 120, seed=3, execution=mc.Execution(chunk, devices))
    assert _same(reference, other)
    np.testing.assert_array_equal(other.final_ids, np.arange(120))


def test_a_chunk_too_large_for_the_memory_is_split_and_changes_nothing(setup, reference, monkeypatch):
    per_run = mc.record_bytes_per_run(CFG)
    assert mc.memory_chunk_limit(CFG, available_bytes=per_run * 1000) == 248  # a quarter, in whole lanes
    assert mc.memory_chunk_limit(CFG, available_bytes=1) == mc.LANES
    monkeypatch.setattr(mc, "available_memory_bytes", lambda: 4 * per_run * 7 * mc.LANES)  # room for 7 lanes
    chunks = []
    other = mc.simulate(setup, CFG, 120, seed=3, execution=mc.Execution(1000), progress=chunks.append)
    assert [p.done for p in chunks] == [40, 80, 120]  # at most 7 lanes each, evened out: three chunks of 40
    assert _same(reference, other)


@pytest.mark.slow
def test_the_largest_chunk_per_device_gives_the_bits_of_small_chunks(setup):
    cov = kf.nominal_covariance(setup, CFG)
    big = mc.run_chunk(setup, CFG, cov, 3, np.arange(mc.MAX_CHUNK_PER_DEVICE))
    small = mc.run_chunk(setup, CFG, cov, 3, np.arange(120))  # the reference's chunk program
    for f in small:
        np.testing.assert_array_equal(big[f][:120], small[f], err_msg=f)
    chunks = []
    mc.simulate(setup, CFG, 1024, seed=3, execution=mc.Execution(5000), progress=chunks.append)
    assert [p.done for p in chunks] == [512, 1024]  # cut to the cap (512): big's program


CFG_C = CFG._replace(filter=kf.FilterConfig(covariance="computed"))


@pytest.fixture(scope="module")
def reference_computed(setup):
    return mc.simulate(setup, CFG_C, 120, seed=3, execution=mc.Execution(1000))


@pytest.mark.parametrize("chunk,devices", [(7, 2), pytest.param(40, 1, marks=pytest.mark.slow)])
def test_per_run_covariance_run_i_is_identical_for_any_chunk_size_and_device_count(setup, reference_computed, chunk, devices):
    """The fused Kalman step writes its products out (kalman.mat_mat): a batched dot's bits could depend on the batch.
    On two devices each runs the one-device program on its half (montecarlo.dispatch_chunk); a program
    partitioned over both (jit following the keys' sharding, or shard_map) gave other bits."""
    other = mc.simulate(setup, CFG_C, 120, seed=3, execution=mc.Execution(chunk, devices))
    assert _same(reference_computed, other)
    for h in kf.Health._fields:
        np.testing.assert_array_equal(getattr(reference_computed.block_health, h), getattr(other.block_health, h))
    np.testing.assert_array_equal(reference_computed.block_sigma2, other.block_sigma2)


CFG_SAMPLE = CFG._replace(filter=kf.FilterConfig(covariance="computed", model_rate="sample"))


def test_per_run_sample_model_run_i_is_identical_for_any_chunk_size(setup):
    """model_rate="sample" (CFG_C has the default "step") accumulates Phi and Q over every sample, written out as the rest."""
    ref = mc.simulate(setup, CFG_SAMPLE, 24, seed=3, execution=mc.Execution(1000))
    other = mc.simulate(setup, CFG_SAMPLE, 24, seed=3, execution=mc.Execution(7, 2))
    assert _same(ref, other)
    np.testing.assert_array_equal(ref.block_sigma2, other.block_sigma2)


@pytest.mark.slow
def test_per_run_sample_model_run_ranges_merge_into_the_single_process_result(setup):
    ref = mc.simulate(setup, CFG_SAMPLE, 120, seed=3, execution=mc.Execution(1000))
    parts = [
        mc.simulate(setup, CFG_SAMPLE, 120, seed=3, run_range=(100, 120), execution=mc.Execution(9)),
        mc.simulate(setup, CFG_SAMPLE, 120, seed=3, run_range=(0, 100), execution=mc.Execution(64)),
    ]
    assert _same(ref, statistics.merge(parts))


@pytest.mark.slow
def test_per_run_covariance_largest_chunk_gives_the_bits_of_small_chunks(setup):
    big = mc.run_chunk(setup, CFG_C, None, 3, np.arange(mc.MAX_CHUNK_PER_DEVICE))
    small = mc.run_chunk(setup, CFG_C, None, 3, np.arange(120))  # the reference's chunk program
    for f in small:
        np.testing.assert_array_equal(big[f][:120], small[f], err_msg=f)


@pytest.mark.slow
def test_run_ranges_merge_into_the_single_process_result(setup, reference):
    parts = [
        mc.simulate(setup, CFG, 120, seed=3, run_range=(100, 120), execution=mc.Execution(9)),
        mc.simulate(setup, CFG, 120, seed=3, run_range=(0, 100), execution=mc.Execution(64)),
    ]
    merged = statistics.merge(parts)
    assert _same(reference, merged)
    for f in statistics.FIELDS:
        np.testing.assert_array_equal(statistics.summarize(merged).std[f], statistics.summarize(reference).std[f])
    with pytest.raises(ValueError, match="run_range: 50:120 must start and end on a multiple of 100"):
        mc.simulate(setup, CFG, 120, seed=3, run_range=(50, 120))
    with pytest.raises(ValueError, match="appears in two parts"):
        statistics.merge([parts[0], parts[0]])


def test_chunks_are_evened_out_so_that_a_study_compiles_one_chunk_shape():
    assert mc.balanced_chunk(10_000, 1024, 16) == 1008  # 10 chunks, not 9 of 1024 and one of 784
    assert mc.balanced_chunk(1100, 512, 8) == 368
    assert mc.balanced_chunk(120, 7, 8) == 7  # rounding to full lanes never exceeds the chunk asked for
    assert mc.balanced_chunk(100, 512, 8) == 104


def test_a_different_seed_gives_different_runs(setup, reference):
    other = mc.simulate(setup, CFG, 120, seed=4, execution=mc.Execution(1000))
    assert not np.any(np.all(other.final["euler"] == reference.final["euler"], axis=-1))


def test_summary_statistics_equal_direct_numpy(setup, reference):
    out = mc.run_chunk(setup, CFG, kf.nominal_covariance(setup, CFG), 3, np.arange(120))
    s = statistics.summarize(reference)
    for f in statistics.FIELDS:
        np.testing.assert_allclose(s.mean[f], out[f].mean(0), rtol=1e-10, atol=1e-18)
        np.testing.assert_allclose(s.std[f], out[f].std(0, ddof=1), rtol=1e-6, atol=1e-15)
        np.testing.assert_allclose(s.rms[f], np.sqrt((out[f] ** 2).mean(0)), rtol=1e-10, atol=1e-18)
        np.testing.assert_array_equal(reference.final[f], out[f][:, -1])


def test_shared_and_per_run_covariance_give_the_same_statistics(setup):
    cfg_c = CFG._replace(filter=kf.FilterConfig(covariance="computed"))
    a = mc.simulate(setup, CFG, 120, seed=1, execution=mc.Execution(1000))  # the reference's chunk program
    b = mc.simulate(setup, cfg_c, 120, seed=1, execution=mc.Execution(1000))
    sa, _, _ = statistics.sigma_ci(a.final["euler"])
    sb, _, _ = statistics.sigma_ci(b.final["euler"])
    # same keys, same noise: far closer than the Monte Carlo error (+-13 % at N = 120)
    np.testing.assert_allclose(sa / sb, 1.0, atol=0.05)
    np.testing.assert_allclose(
        statistics.summarize(a).filter_sigma[-1, :3] / statistics.summarize(b).filter_sigma[-1, :3], 1.0, atol=0.05
    )


def _shapes(jaxpr, out):
    for eqn in jaxpr.eqns:
        for v in eqn.outvars:
            out.add(tuple(getattr(v.aval, "shape", ())))
        for p in eqn.params.values():
            for sub in p if isinstance(p, (list, tuple)) else [p]:
                inner = getattr(sub, "jaxpr", None)
                if inner is not None:
                    _shapes(getattr(inner, "jaxpr", inner), out)
    return out


def test_nominal_mode_keeps_the_covariance_out_of_the_runs(setup):
    """Guard against an accidental per-run covariance (about 30x the cost): in nominal mode
    no per-run (batched) n x n matrix may appear anywhere in the batched program."""
    n = kf.n_states(CFG.filter)
    keys = jax.vmap(lambda i: mc.run_key(0, i))(np.arange(8, dtype=np.uint32))

    def per_run_matrices(cfg):
        cov = kf.nominal_covariance(setup, cfg) if cfg.filter.covariance == "nominal" else None
        f = jax.vmap(lambda k: mc._per_run(setup, cfg, cov, k))
        shapes = _shapes(jax.make_jaxpr(f)(keys).jaxpr, set())
        return {s for s in shapes if len(s) >= 3 and s[0] == 8 and s[-2:] == (n, n)}

    assert per_run_matrices(CFG) == set()
    assert per_run_matrices(CFG._replace(filter=kf.FilterConfig(covariance="computed")))


def test_confidence_intervals():
    # Wilson-Hilferty against tabulated chi-square quantiles (99 dof): 73.361, 128.422
    assert statistics.chi2_quantile(99, -1.959963984540054) == pytest.approx(73.361, rel=1e-3)
    assert statistics.chi2_quantile(99, 1.959963984540054) == pytest.approx(128.422, rel=1e-3)
    x = np.random.default_rng(0).normal(0, 2.0, size=(4000, 1))
    s, lo, hi = statistics.sigma_ci(x)
    assert lo[0] < 2.0 < hi[0] and (hi[0] - lo[0]) / s[0] == pytest.approx(2 * 1.96 / math.sqrt(2 * 3999), rel=0.02)


def test_bad_study_arguments(setup):
    with pytest.raises(ValueError, match="runs: must be a whole number >= 1, got 0"):
        mc.simulate(setup, CFG, 0)
    with pytest.raises(ValueError, match="chunk_size"):
        mc.simulate(setup, CFG, 10, execution=mc.Execution(0))
    with pytest.raises(ValueError, match="devices: must be between 1 and"):
        mc.simulate(setup, CFG, 10, execution=mc.Execution(n_devices=64))
