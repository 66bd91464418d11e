"""ament_python package of the launch files and the configuration; ``config`` is a symlink to the
repository's ``../../../config``, installed to ``share/formpursuit_bringup/config`` where
``formpursuit.settings.config.installed_config_dir`` finds it without the source tree."""

from glob import glob

from setuptools import setup

package_name = "formpursuit_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", sorted(glob("launch/*.launch.py"))),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
        ("share/" + package_name + "/config/scenarios", sorted(glob("config/scenarios/*.yaml"))),
        ("share/" + package_name + "/config/rosters", sorted(glob("config/rosters/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="formpursuit maintainers",
    maintainer_email="formpursuit@example.com",
    description="ros2 launch files of the formpursuit team (simulated, real, one robot), generated from the "
                "Python launcher's plan, and the formpursuit configuration files",
    license="MIT",
)
