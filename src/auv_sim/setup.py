from setuptools import setup

PACKAGE = "auv_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # `ros2 run` looks for <prefix>/lib/<package>/<executable>; pip ignores setup.cfg, so ship them as data.
        (f"lib/{PACKAGE}", ["lib/simulator"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="auv-pathfollow maintainers",
    maintainer_email="auv-pathfollow@example.org",
    description="REMUS 100 5-DOF plant (Prestero's model, roll neglected) "
                "and the lockstep simulator node that owns /clock.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["simulator = auv_sim.simulator_node:main"]},
)
