"""Install bridge_controller as an ament_python package.

Console scripts go to lib/bridge_controller/, where ros2 run finds them.
"""

from setuptools import find_packages, setup

PACKAGE = "bridge_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    package_data={},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description=(
        "Active tendon controllers: sensor operators, hydraulic "
        "servomechanism, safety limits, lifecycle tendon node and activation supervisor."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
