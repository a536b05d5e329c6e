"""Install bridge_monitor as an ament_python package (console scripts go to lib/bridge_monitor/)."""

from setuptools import find_packages, setup

PACKAGE = "bridge_monitor"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/layouts", ["layouts/bridge_live.json"]),
    ],
    # the live view's operator page (static files, vendored plotting library)
    package_data={PACKAGE: ["live_page/*.*", "live_page/vendor/*"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Bridge control developers",
    maintainer_email="bridge-control@example.org",
    description=(
        "Monitor for the controlled bridge: running statistics, control power, "
        "output-only identification, flutter margin; bag recorder, player and reports."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "identify = bridge_monitor.identify_cli:main",
            "bridge-identify = bridge_monitor.identify_cli:main",
            "monitor = bridge_monitor.monitor_node:main",
            "record = bridge_monitor.recorder_node:main",
            "play = bridge_monitor.player_node:main",
            "live = bridge_monitor.live_node:main",
            "bag_info = bridge_monitor.bag_info:main",
            "report = bridge_monitor.report_cli:main",
            "bridge-report = bridge_monitor.report_cli:main",
        ],
    },
)
