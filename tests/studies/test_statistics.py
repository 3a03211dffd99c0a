"""Block partials: what a block keeps of its runs."""

import numpy as np

from aligncore.studies.statistics import BLOCK, FIELDS, BlockPartial


def test_a_block_keeps_none_of_its_runs_records():
    """A block holds sums and final records only; a view would keep every run's records alive
    (1 GB at 10,000 runs x 600 s, the RSS of a 10,000-run compare)."""
    rng = np.random.default_rng(0)
    shape = {"phi": (7, 3), "euler": (7, 3), "error": (7, 13), "nees": (7, 3)}
    assert set(shape) == set(FIELDS)
    runs = {f: rng.standard_normal((BLOCK, *s)) for f, s in shape.items()}
    part = BlockPartial.of_runs(np.arange(BLOCK), runs)
    for f, v in runs.items():
        for kept in (part.sum[f], part.sumsq[f], part.final[f]):
            assert not np.shares_memory(kept, v), f
        np.testing.assert_array_equal(part.final[f], v[:, -1])
