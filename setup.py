"""ament_python package definition for vbi_ros.

`colcon build` installs the node executables into ``lib/vbi_ros`` (what ``ros2 run``
looks for, via setup.cfg's ``install_scripts``) and the parameter files into
``share/vbi_ros/config``.  ``pip install .`` ignores ``install_scripts`` and puts the same
console scripts on the virtual environment's PATH.

``install_requires`` lists the Python libraries the code imports; ROS 2 itself (rclpy and
the message packages) is not on it: it comes from ROS (apt, or the ``ros-jazzy-*`` wheels
of requirements.txt), declared in package.xml.  ``pip install .[foxglove]`` adds the
optional Foxglove live view (``foxglove_bridge``).
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "vbi_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    # the accelerometers' anti-alias designs, kept so that a run need not import scipy.signal,
    # and the prebuilt kernels when `python -m vbi_ros.kernels` has built them (this machine's)
    package_data={PACKAGE + ".physics": ["anti_alias_designs.json", "prebuilt/_prebuilt_kernels_*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml") + glob("config/*.json")),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    python_requires=">=3.10",
    install_requires=[
        "setuptools",
        "numpy>=1.26",
        "scipy>=1.11",
        "pyyaml>=6.0",
        "numba>=0.60",
        "mcap>=1.2",
        "zstandard>=0.22",
        "lz4>=4.3",
        "matplotlib>=3.8",
        "tqdm>=4.66",
        "dask[distributed]>=2024.1",     # vbi-campaign runs its passes on a dask cluster
    ],
    extras_require={
        # foxglove_bridge: the Foxglove WebSocket live view
        "foxglove": ["foxglove-sdk>=0.30"],
    },
    zip_safe=True,
    maintainer="vbi_ros developers",
    maintainer_email="vbi-ros@example.com",
    description="Drive-by bridge scanning vehicle emulator for ROS 2 Jazzy",
    license="Apache-2.0",
    license_files=["LICENSE"],
    entry_points={
        "console_scripts": [
            "vbi-simulate = vbi_ros.cli.simulate:main",
            "vbi-scan = vbi_ros.cli.scan:main",
            "identifier = vbi_ros.nodes.launcher:identifier",
            "bridge_sim = vbi_ros.nodes.launcher:bridge_sim",
            "recorder = vbi_ros.nodes.launcher:recorder",
            "player = vbi_ros.nodes.launcher:player",
            "foxglove_bridge = vbi_ros.nodes.launcher:foxglove_bridge",
            "monitor = vbi_ros.nodes.launcher:monitor",
            "vbi-bag = vbi_ros.cli.bag:main",
            "vbi-plot = vbi_ros.cli.plot:main",
            "vbi-campaign = vbi_ros.cli.campaign:main",
        ],
    },
)
