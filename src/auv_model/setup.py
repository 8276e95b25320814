from setuptools import setup

PACKAGE = "auv_model"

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
    description="ROS-free models the graph shares: REMUS 100 coefficients, state layout, model terms, hull, world.",
    license="Apache-2.0",
)
