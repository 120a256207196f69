"""ament_python package setup: colcon and pip both build from this file."""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "xirvio_ros"


def _requirements() -> list[str]:
    lines = (Path(__file__).parent / "requirements.txt").read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/models", glob("models/*.ts") + glob("models/*.md")),
    ],
    install_requires=_requirements(),
    zip_safe=True,
    maintainer="xirvio_ros maintainers",
    maintainer_email="maintainers@xirvio-ros.invalid",
    description="XIRVIO visual-inertial odometry for ROS 2 Jazzy",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "vio_node = xirvio_ros.node:main",
            "xirvio = xirvio_ros.cli:main",
        ],
    },
)
