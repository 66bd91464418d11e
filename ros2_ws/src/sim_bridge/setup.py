"""ament_python package of the simulator node; the module is a symlink to ../../../sim_bridge/sim_bridge."""

from setuptools import setup

package_name = "sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="formpursuit maintainers",
    maintainer_email="formpursuit@example.com",
    description="Simulator node standing in for motion capture and TurtleBot3 bases",
    license="MIT",
    entry_points={"console_scripts": ["sim = sim_bridge.sim_node:main"]},
)
