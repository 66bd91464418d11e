# ROS 2 Jazzy image that runs the formpursuit nodes with the system rclpy (no ROS wheels, no torch).
#   docker build -t formpursuit .
#   docker run --rm formpursuit                                   # 6 defenders vs the simulator, 60 s bound
#   docker run --rm formpursuit formpursuit-launch --defenders 8 --record /tmp/run.mcap
#   docker run --rm formpursuit ros2 run formpursuit_nodes defender --ros-args -p id:=0   # one node
# The launcher puts every node in a network namespace of its own when the container may create one
# (--cap-add SYS_ADMIN); otherwise it warns and relies on the container's own network namespace and the
# loopback Fast DDS profile. For real robots use the host network and your lab's ROS_DOMAIN_ID instead:
#   docker run --rm --network host -e ROS_DOMAIN_ID=... formpursuit formpursuit-launch --roster <your roster> ...
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# The core's dependencies from Ubuntu (numpy, pyyaml, matplotlib, tqdm); colcon; iproute2 + util-linux for
# the launcher's network namespace (ip, unshare).
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-pip python3-setuptools python3-numpy python3-yaml python3-matplotlib python3-tqdm \
        python3-colcon-common-extensions iproute2 util-linux \
    && rm -rf /var/lib/apt/lists/*

# Recording (--record, formpursuit-replay, formpursuit-plot-run): the same pins as requirements-ros.txt.
RUN pip3 install --break-system-packages \
        mcap==1.6.0 mcap-ros2-support==0.6.0 lz4==4.4.5 zstandard==0.26.0

WORKDIR /opt/formpursuit
COPY . /opt/formpursuit

# The core (and the console scripts formpursuit, formpursuit-launch, ...) from the copied repository,
# editable so that its config/ folder and the Fast DDS profile in ros/ stay where the code looks for them.
# --no-deps: the dependencies above come from apt, rclpy from /opt/ros/jazzy.
RUN pip3 install --break-system-packages --no-deps --no-build-isolation -e /opt/formpursuit

# The colcon workspace (ament_python packages formpursuit_msgs_py, formpursuit_nodes, sim_bridge, whose
# modules are symlinks into src/ and sim_bridge/, and formpursuit_bringup: the ros2 launch files and
# config/), built into /opt/formpursuit_ws; e.g. ros2 launch formpursuit_bringup sim_team.launch.py.
RUN source /opt/ros/jazzy/setup.bash \
    && colcon build --base-paths ros2_ws/src \
        --build-base /opt/formpursuit_ws/build --install-base /opt/formpursuit_ws/install \
        --event-handlers console_direct- summary+ \
    && rm -rf /opt/formpursuit_ws/build log

RUN printf '%s\n' '#!/bin/bash' 'set -e' \
        'source /opt/ros/jazzy/setup.bash' \
        'source /opt/formpursuit_ws/install/setup.bash' \
        'unset ROS_AUTOMATIC_DISCOVERY_RANGE' \
        'exec "$@"' > /usr/local/bin/formpursuit-entrypoint \
    && chmod +x /usr/local/bin/formpursuit-entrypoint \
    && /usr/local/bin/formpursuit-entrypoint python3 -c \
        "import rclpy, formpursuit_nodes.launch.launcher, sim_bridge.sim_node, formpursuit_nodes.station.recorder_node; print(rclpy.__file__)"

ENTRYPOINT ["/usr/local/bin/formpursuit-entrypoint"]
CMD ["formpursuit-launch", "--defenders", "6", "--policy", "schedule", "--seed", "0", "--timeout", "60"]
