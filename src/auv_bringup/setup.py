from pathlib import Path

from setuptools import setup

PACKAGE = "auv_bringup"
# the workspace's config/ (params, vehicle, scenarios, sets, campaigns), installed as share/auv_bringup/config: the
# defaults auv-launch, auv-campaign and `ros2 run` find from any working directory (launch_config.default_config)
CONFIG = Path("../../config")
CONFIG_FILES = sorted(path for path in CONFIG.rglob("*.yaml"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # `ros2 run` looks for <prefix>/lib/<package>/<executable>; pip ignores setup.cfg, so ship them as data.
        (f"lib/{PACKAGE}", ["lib/recorder", "lib/composed", "lib/viewer"]),
        *((str(Path(f"share/{PACKAGE}/config") / folder.relative_to(CONFIG)),
           [str(path) for path in CONFIG_FILES if path.parent == folder])
          for folder in sorted({path.parent for path in CONFIG_FILES})),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="auv-pathfollow maintainers",
    maintainer_email="auv-pathfollow@example.org",
    description="Bringing up the whole graph: the launcher, the MCAP recorder and replayer, and the report.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["auv-launch = auv_bringup.launch:main",
                                      "recorder = auv_bringup.recorder_node:main",
                                      "composed = auv_bringup.composed:main",
                                      "auv-replay = auv_bringup.replay:main",
                                      "auv-report = auv_bringup.report:main",
                                      "auv-campaign = auv_bringup.campaign:main",
                                      "viewer = auv_bringup.viewer_node:main"]},
)
