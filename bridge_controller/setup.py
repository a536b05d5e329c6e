"""Install bridge_controller as an ament_python package (scripts go to lib/bridge_controller/)."""

from setuptools import find_packages, setup

PACKAGE = "bridge_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # the same parameter file, for `--params-file`
        (f"share/{PACKAGE}/config", [f"{PACKAGE}/config/tendons.yaml"]),
    ],
    package_data={PACKAGE: ["config/*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description=(
        "Active tendon controllers: sensor operators, hydraulic servomechanism, safety limits, "
        "lifecycle tendon node and activation supervisor."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "tendon = bridge_controller.tendon_node:main",
            "supervisor = bridge_controller.supervisor_node:main",
        ],
    },
)
