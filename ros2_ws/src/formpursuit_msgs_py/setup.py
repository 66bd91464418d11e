"""ament_python package of the wire contract; the module is a symlink to ../../../src/formpursuit_msgs_py."""

from setuptools import setup

package_name = "formpursuit_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="formpursuit maintainers",
    maintainer_email="formpursuit@example.com",
    description="formpursuit wire contract: topics, QoS, codecs to standard ROS 2 messages",
    license="MIT",
    entry_points={"console_scripts": []},
)
