"""The frame tree composes parent -> child transforms as tf2 does, and says what it lacks."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from refining_policy.frames import FrameTransform, FrameTree, rotation_matrix

RNG = np.random.default_rng(3)


def random_transform(parent: str, child: str) -> tuple[FrameTransform, np.ndarray]:
    """A transform and its 4x4 matrix."""
    p, rot = RNG.normal(size=3), Rotation.random(random_state=RNG)
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rot.as_matrix(), p
    return FrameTransform(parent, child, (*p.tolist(), *rot.as_quat().tolist())), matrix


def test_rotation_matrix_is_scipys():
    for q in Rotation.random(20, random_state=RNG).as_quat():
        assert np.allclose(rotation_matrix(*q), Rotation.from_quat(q).as_matrix(), atol=1e-15)


def test_a_chain_composes_to_the_product_of_its_transforms_and_a_newer_one_replaces():
    names = ["odom", "base_link", "arm", "wrist", "palm"]
    transforms, matrices = zip(*(random_transform(a, b) for a, b in zip(names, names[1:])))
    tree = FrameTree()
    tree.update(reversed(transforms))  # the order within a message does not matter
    p, r = tree.pose("base_link", "palm")
    expected = matrices[1] @ matrices[2] @ matrices[3]
    assert np.allclose(p, expected[:3, 3], atol=1e-12)
    assert np.allclose(r, expected[:3, :3], atol=1e-12)
    assert tree.pose("palm", "palm")[0].tolist() == [0.0, 0.0, 0.0]
    moved, matrix = random_transform("arm", "wrist")
    tree.update([moved])
    expected = matrices[1] @ matrix @ matrices[3]
    assert np.allclose(tree.pose("base_link", "palm")[0], expected[:3, 3], atol=1e-12)


def test_a_missing_link_or_a_loop_is_named():
    tree = FrameTree()
    tree.update([random_transform("wrist", "palm")[0]])
    with pytest.raises(
        LookupError, match="no transform to 'wrist' \\(on the way to 'base_link'\\)"
    ):
        tree.pose("base_link", "palm")
    tree.update([random_transform("palm", "wrist")[0]])
    with pytest.raises(LookupError, match="the parents of 'palm' loop"):
        tree.pose("base_link", "palm")
