"""Install bridge_plant as an ament_python package (console scripts go to lib/bridge_plant/)."""

from setuptools import find_packages, setup

PACKAGE = "bridge_plant"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    package_data={PACKAGE: ["presets/*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description=(
        "Bridge deck model, aerodynamics, buffeting wind, frequency-domain theory of the 1978 "
        "thesis, control design, time-domain plant, plant node and in-process simulator."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant = bridge_plant.plant_node:main",
        ],
    },
)
