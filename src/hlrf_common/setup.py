from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hlrf_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.xml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description=(
        "Node plumbing every hlrf node shares: life cycle, parameter tables and validation, "
        "waits on futures, single-goal action servers, the DDS set-up (Fast DDS profiles). No "
        "domain logic."
    ),
    license="Apache-2.0",
)
