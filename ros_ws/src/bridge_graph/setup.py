"""Install bridge_graph as an ament_python package (a library: no executables)."""

from setuptools import find_packages, setup

PACKAGE = "bridge_graph"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description="The bridge graph's contract: cable ids, topics, frames, modes, stamps, units.",
    license="Apache-2.0",
)
