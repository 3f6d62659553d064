# palm pickup on a regular ROS 2 Jazzy install (the official image: Ubuntu 24.04, Python 3.12,
# rclpy and the message packages from apt). It builds the same workspace with colcon and runs
# the same entry point as `scripts/run.sh`. Build from the repository root:
#   docker build -f docker/Dockerfile -t palm-pickup .
#   docker run --rm -v "$PWD/runs:/ws/runs" palm-pickup            # one corner trial + bag
#   docker run --rm palm-pickup ros2 run palm_bags bag_info /ws/runs/<run>/bag
FROM ros:jazzy

RUN apt-get update && apt-get install -y --no-install-recommends \
      python3-pip python3-numpy python3-scipy python3-matplotlib python3-yaml \
      ros-jazzy-geometry-msgs ros-jazzy-sensor-msgs ros-jazzy-nav-msgs ros-jazzy-std-srvs \
      ros-jazzy-trajectory-msgs ros-jazzy-visualization-msgs ros-jazzy-diagnostic-msgs \
      ros-jazzy-rosgraph-msgs ros-jazzy-pinocchio ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*
# What apt does not ship, at the versions requirements.lock pins.
RUN pip3 install --break-system-packages --no-cache-dir \
      pybullet==3.2.7 mcap==1.6.0 mcap-ros2-support==0.6.0 geomdl==5.4.0 rosbags==0.11.9

WORKDIR /ws
COPY ros_ws/src ./src
RUN . /opt/ros/jazzy/setup.sh && colcon build --event-handlers console_direct-

ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
SHELL ["/bin/bash", "-c"]
ENTRYPOINT ["/bin/bash", "-c", ". /opt/ros/jazzy/setup.bash && . /ws/install/setup.bash && exec \"$@\"", "--"]
CMD ["ros2", "run", "palm_bringup", "bringup", "--trial", "--output", "/ws/runs"]
