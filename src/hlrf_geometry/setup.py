from setuptools import find_packages, setup

PACKAGE = "hlrf_geometry"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description=(
        "The frames the sim and perception share: Mounting, beam rays, ray-plane ranges, pose and "
        "plane conversions, the mounting-file format. Pure numpy."
    ),
    license="Apache-2.0",
)
