from setuptools import setup

PACKAGE = "auv_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="auv-pathfollow maintainers",
    maintainer_email="auv-pathfollow@example.org",
    description="Shared interface contract of the auv-pathfollow graph: topic and frame names, QoS profiles, "
                "message conversions, parameter handling.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
