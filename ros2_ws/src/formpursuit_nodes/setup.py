"""ament_python package of the robot nodes; the module is a symlink to ../../../src/formpursuit_nodes.

Executables go to lib/formpursuit_nodes (setup.cfg), so ``ros2 run formpursuit_nodes defender`` works.
"""

from setuptools import setup

package_name = "formpursuit_nodes"

setup(
    name=package_name,
    version="0.1.0",
    # the layers of the package (src/formpursuit_nodes/*/): setuptools lists no subpackage by itself here
    packages=[package_name] + [f"{package_name}.{layer}" for layer in ("kit", "robot", "station", "launch")],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # found there by formpursuit_nodes.launch.processes.find_loopback_profile:
        ("share/" + package_name + "/ros", ["fastdds_loopback.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="formpursuit maintainers",
    maintainer_email="formpursuit@example.com",
    description="formpursuit defender, attacker, shape commander and recorder nodes; launcher and its "
                "process harness, replay, plots",
    license="MIT",
    entry_points={
        "console_scripts": [
            "defender = formpursuit_nodes.robot.defender_node:main",
            "team = formpursuit_nodes.robot.team_node:main",
            "referee = formpursuit_nodes.station.referee_node:main",
            "attacker = formpursuit_nodes.robot.attacker_node:main",
            "commander = formpursuit_nodes.station.commander_node:main",
            "recorder = formpursuit_nodes.station.recorder_node:main",
            "safety = formpursuit_nodes.robot.safety_node:main",
            "estop = formpursuit_nodes.station.estop:main",
            "launch = formpursuit_nodes.launch.launcher:main",
            "replay = formpursuit_nodes.station.replay:main",
            "plot_run = formpursuit_nodes.station.plot_run:main",
            "view = formpursuit_nodes.station.view_node:main",
        ],
    },
)
