from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hlrf_perception"

# Console scripts: installed under lib/hlrf_perception/ so that `ros2 run hlrf_perception EXE`
# finds them.
CONSOLE_SCRIPTS = [
    "plane_detector = hlrf_perception.plane_detector_node:main",
    "frames = hlrf_perception.frames_node:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Hand-eye geometry, sweep assembly, plane estimators and the plane_detector node.",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
