"""Shared test fixtures and reference data (paper's verification case, physics-notes §1)."""
import numpy as np
import pytest

#: the paper's bridge (Sect. 22.3.1)
PAPER_BRIDGE = dict(length=30.0, elastic_modulus=27.5e9, second_moment_of_area=0.175,
                    mass_per_length=1000.0, elements=40)
#: f_n of physics-notes §1 (Hz), computed there from f_n = (n²π/2L²)√(EI/m̄)
PAPER_FREQUENCIES = np.array([3.8288, 15.3152, 34.4592, 61.2608, 95.7200])


class SineProfile:
    """r(x) = A sin(2πx/λ): an independent, analytic road for reference solutions."""

    def __init__(self, amplitude, wavelength):
        self.a, self.k = amplitude, 2 * np.pi / wavelength

    def height(self, x):
        return self.a * np.sin(self.k * np.asarray(x, float))

    def slope(self, x):
        return self.a * self.k * np.cos(self.k * np.asarray(x, float))

    def curvature(self, x):
        return -self.a * self.k**2 * np.sin(self.k * np.asarray(x, float))


@pytest.fixture(scope="module")
def env():
    """This test module's ROS 2 environment (ros_helpers.ros_env: its own ROS_DOMAIN_ID,
    discovery on this machine only), also put into this process for in-process nodes.
    Modules that run the colcon-installed executables override it with installed_env."""
    pytest.importorskip("rclpy")
    from ros_helpers import apply_env, ros_env
    e = ros_env()
    apply_env(e)
    return e


@pytest.fixture
def paper_bridge():
    from vbi_ros.physics.beam import Bridge
    return Bridge(**PAPER_BRIDGE)


@pytest.fixture(scope="session")
def colcon_ws(tmp_path_factory):
    """A colcon workspace holding this repository, built (``install/``): test/colcon_ws.py."""
    from colcon_ws import build_workspace
    return build_workspace(tmp_path_factory.mktemp("colcon"))
