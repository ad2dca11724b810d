"""ament_python build of hydrodrive_ros (colcon build / pip)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hydrodrive_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hydrodrive_ros maintainers",
    maintainer_email="maintainers@hydrodrive-ros.org",
    description="Three-mode wheel-speed control of a hydrostatic drivetrain with sensor backlash.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "can_bridge = hydrodrive_ros.nodes.can_bridge:main",
            "controller = hydrodrive_ros.nodes.controller:main",
            "plant_sim = hydrodrive_ros.nodes.plant_sim:main",
            "twist_to_wheels = hydrodrive_ros.nodes.twist_to_wheels:main",
            "hydrodrive = hydrodrive_ros.cli:main",
        ],
    },
)
