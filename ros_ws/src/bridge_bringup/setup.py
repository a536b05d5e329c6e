"""Install bridge_bringup as an ament_python package (console scripts go to lib/bridge_bringup/)."""

from setuptools import find_packages, setup

PACKAGE = "bridge_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    package_data={PACKAGE: ["scenarios/*.yaml", "scenarios/*.csv", "config/*.xml"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description=(
        "The bridge graph's system layer: scenarios, the graph runner, node grouping, simulated "
        "bags, bridge-sim, bridge-analyze and bridge-tls (the TLS links)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "run = bridge_bringup.runner:main",
            "sim = bridge_bringup.sim_cli:main",
            "bridge-sim = bridge_bringup.sim_cli:main",
            "analyze = bridge_bringup.analyze_cli:main",
            "bridge-analyze = bridge_bringup.analyze_cli:main",
            "tls = bridge_bringup.tls_cli:main",
            "bridge-tls = bridge_bringup.tls_cli:main",
        ],
    },
)
