"""The paper's arms: closed-form kinematics agree with the paper and with finite differences."""

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.planar import PlanarArm
from tests.helpers import (
    finite_difference_jacobian,
    paper_planar_arm,
    paper_spatial_arm,
    random_configuration,
)


def test_planar_arm_starts_where_the_paper_says():
    config = Configuration(paper_planar_arm(), np.deg2rad([180, -90, -90]))
    np.testing.assert_allclose(config.position, [-0.2, 0.4, 0.0], atol=1e-12)


def test_spatial_arm_starts_where_the_paper_says():
    config = Configuration(paper_spatial_arm(), np.deg2rad([90, -90, -90, 45]))
    np.testing.assert_allclose(config.position[[0, 2]], [0.0, 0.3914], atol=5e-5)


@pytest.mark.parametrize("make_arm", [paper_planar_arm, paper_spatial_arm])
def test_jacobian_matches_finite_differences(make_arm):
    arm = make_arm()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = random_configuration(arm, rng)
        config = Configuration(arm, q)
        np.testing.assert_allclose(config.jacobian, finite_difference_jacobian(arm, q), atol=1e-7)


def test_dh_arm_with_prismatic_joint_and_offsets_matches_finite_differences():
    links = [DHLink(0.3, 0.1, 0.05, 0.2), DHLink(-1.2, 0.2, 0.0, 0.0, prismatic=True),
             DHLink(0.7, 0.15, 0.1, -0.4)]
    arm = ModifiedDHArm(links, [-3, -0.5, -3], [3, 0.5, 3], tool=(0.05, 0.02, 0.1))
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_configuration(arm, rng)
        np.testing.assert_allclose(
            Configuration(arm, q).jacobian, finite_difference_jacobian(arm, q), atol=1e-7
        )


def test_rotation_is_orthonormal():
    arm = paper_spatial_arm()
    config = Configuration(arm, np.array([0.3, -0.4, 0.2, 1.0]))
    np.testing.assert_allclose(config.rotation @ config.rotation.T, np.eye(3), atol=1e-12)


@pytest.mark.parametrize(
    ("lengths", "lower", "upper"),
    [([0.5, -0.4], [-1, -1], [1, 1]), ([0.5, 0.4], [-1, 1], [1, 1]), ([0.5], [0.0], [np.nan])],
)
def test_bad_planar_arms_are_rejected(lengths, lower, upper):
    with pytest.raises(ModelInputError):
        PlanarArm(lengths, lower, upper)


def test_configuration_rejects_wrong_shape_and_nan():
    arm = paper_planar_arm()
    with pytest.raises(ModelInputError, match="shape"):
        Configuration(arm, np.zeros(2))
    with pytest.raises(ModelInputError, match="non-finite"):
        Configuration(arm, np.array([0.0, np.nan, 0.0]))
