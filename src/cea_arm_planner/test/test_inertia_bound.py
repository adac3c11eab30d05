"""mu2 from the model's grid bounds, cached on disk."""

import pytest

from cea_arm_model import load_params
from cea_arm_planner.inertia_bound import inertia_bound

PARAMS = load_params()


def test_report_mu2_is_computed_once_then_read_from_the_cache(tmp_path):
    mu2, source = inertia_bound(PARAMS, 4, cache_dir=tmp_path)
    assert source == "computed"
    assert mu2 == pytest.approx(10.1986, abs=5e-5)  # doc/reference.md, Q14 (4 per joint)
    again, source = inertia_bound(PARAMS, 4, cache_dir=tmp_path)
    assert source.startswith("cache ") and again == mu2


def test_a_corrupt_cache_is_ignored(tmp_path):
    inertia_bound(PARAMS, 3, cache_dir=tmp_path)
    for path in tmp_path.glob("mu2-*.json"):
        path.write_text("{not json")
    _, source = inertia_bound(PARAMS, 3, cache_dir=tmp_path)
    assert source == "computed"


def test_bad_grid_is_refused(tmp_path):
    with pytest.raises(ValueError, match="samples_per_joint"):
        inertia_bound(PARAMS, 1, cache_dir=tmp_path)
