"""The dataset seam: twin.data.generate:generate_session gives valid, seeded sessions."""

import numpy as np
import pytest

from twin.data.build import DEFAULT_GENERATOR, resolve_generator
from twin.errors import DatasetError


def test_generator_resolves_and_makes_a_session():
    gen = resolve_generator(DEFAULT_GENERATOR)
    s = gen("train", 2, 150, 7)
    assert len(s) == 150 and s.counts.shape == (150, 32) and s.counts.dtype == np.uint16
    assert s.meta["donning"]["session"] == 2 and s.meta["donning"]["seed"] == 7
    again = gen("train", 2, 150, 7)
    np.testing.assert_array_equal(s.counts, again.counts)
    other = gen("train", 3, 150, 7)
    assert not np.array_equal(s.counts, other.counts)
    with pytest.raises(DatasetError, match="unknown user"):
        gen("nobody", 0, 10, 0)


def test_sessions_record_their_donning_and_resume_key():
    from twin.data.build import resume_key
    from twin.fmg.donning import DONNING_SPEC, spec_digest

    gen = resolve_generator(DEFAULT_GENERATOR)
    s = gen("train", 1, 120, 3)
    assert s.meta["donning"]["spec_digest"] == spec_digest()
    assert set(s.meta["donning"]["values"]) == {v.name for v in DONNING_SPEC}
    assert s.meta["resume_key"] == resume_key(DEFAULT_GENERATOR)
    assert resume_key(DEFAULT_GENERATOR)["donning_spec"] == spec_digest()
