import numpy as np
import pytest

from hydrodrive_ros.parameters import ParameterError
from hydrodrive_ros.sim import profiles


def test_ramp_and_steps_by_hand():
    np.testing.assert_allclose(profiles.ramp([[0, 0], [1, 1], [2, 1]], 0.5), [0, 0.5, 1, 1, 1])
    np.testing.assert_allclose(profiles.steps([[0, 0], [1, 2], [2, 2]], 0.5), [0, 0, 2, 2, 2])


def test_paper_profiles():
    ramp = profiles.load("paper_ramp", 0.1)
    both = profiles.load("paper_ramp_step", 0.1)
    assert len(ramp) == 701 and ramp.max() == 2.0 and ramp.min() == -2.0
    assert len(both) == 701 + 600
    assert np.count_nonzero(np.diff(np.sign(both[both != 0]))) == 4


def test_sine():
    s = profiles.sine(1.0, 2.0, 10.0, 0.1)
    assert s[0] == 0.0 and s.max() == pytest.approx(1.0, abs=0.01)


def test_bad_profiles():
    with pytest.raises(ParameterError, match="no profile named 'zigzag'"):
        profiles.load("zigzag", 0.1)
    with pytest.raises(ParameterError, match="increase"):
        profiles.ramp([[0, 0], [0, 1]], 0.1)


def test_join_profile(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("a: {kind: ramp, points: [[0, 0], [1, 1]]}\nb: {kind: steps, points: [[0, 1], [1, 2], [2, 2]]}\n"
                    "ab: {kind: join, parts: [a, b]}\nself: {kind: join, parts: [self]}\n")
    joined = profiles.load("ab", 0.5, path)
    assert joined.tolist() == [0.0, 0.5, 1.0, 1.0, 2.0, 2.0, 2.0]
    with pytest.raises(ParameterError, match="parts must name other profiles"):
        profiles.load("self", 0.5, path)
    held_out = profiles.load("heldout_ramp_step", 0.1)
    assert len(held_out) == 1021 and held_out[0] == 0.0 and held_out.max() == 2.2
