from setuptools import setup

PACKAGE = "auv_guidance"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # `ros2 run` looks for <prefix>/lib/<package>/<executable>; pip ignores setup.cfg, so ship them as data.
        (f"lib/{PACKAGE}", ["lib/guidance"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="auv-pathfollow maintainers",
    maintainer_email="auv-pathfollow@example.org",
    description="Waypoint path following guidance: path-frame errors, LOS and MPC kinematic laws, "
                "real-time obstacle penalty.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["guidance = auv_guidance.guidance_node:main"]},
)
