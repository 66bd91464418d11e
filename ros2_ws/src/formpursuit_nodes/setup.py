"""ament_python package of the robot nodes; the module is a symlink to ../../../src/formpursuit_nodes.

Executables go to lib/formpursuit_nodes (setup.cfg), so ``ros2 run formpursuit_nodes defender`` works.
"""

from setuptools import setup

package_name = "formpursuit_nodes"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # found there by formpursuit_nodes.processes.find_loopback_profile:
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
            "defender = formpursuit_nodes.defender_node:main",
            "team = formpursuit_nodes.team_node:main",
            "referee = formpursuit_nodes.referee_node:main",
            "attacker = formpursuit_nodes.attacker_node:main",
            "commander = formpursuit_nodes.commander_node:main",
            "recorder = formpursuit_nodes.recorder_node:main",
            "safety = formpursuit_nodes.safety_node:main",
            "estop = formpursuit_nodes.estop:main",
            "launch = formpursuit_nodes.launch:main",
            "replay = formpursuit_nodes.replay:main",
            "plot_run = formpursuit_nodes.plot_run:main",
            "view = formpursuit_nodes.view_node:main",
        ],
    },
)
