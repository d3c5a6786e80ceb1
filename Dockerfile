# duckiebot-node in a container on Duckietown's ROS Noetic image, to run
# beside duckiebot-interface on the robot:
#
#   docker build -t duckiebot-odometry --build-arg ARCH=arm64v8 .   # a DB21's Jetson or Raspberry Pi
#   docker build -t duckiebot-odometry --build-arg ARCH=amd64 .     # a laptop, for the simulator
#   docker run --rm --net host -e VEHICLE_NAME -v /data/config:/data/config:ro duckiebot-odometry
#
# The node is built in the first stage by scripts/build-node.sh, OpenSSL
# linked in, so the image it runs in needs no Rust and no libssl of a
# particular version. (Not built here by this repository's tests: that
# needs Docker Hub and, for arm64v8, an arm64 machine or emulation.)
ARG ARCH=amd64
ARG MAJOR=daffy
ARG DOCKER_REGISTRY=docker.io
ARG RUST=1.89.0

FROM ${DOCKER_REGISTRY}/duckietown/dt-ros-commons:${MAJOR}-${ARCH} AS build
ARG RUST
RUN apt-get update \
  && apt-get install -y --no-install-recommends ca-certificates curl build-essential libssl-dev pkg-config \
  && rm -rf /var/lib/apt/lists/*
RUN curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal --default-toolchain ${RUST}
ENV PATH=/root/.cargo/bin:${PATH}
WORKDIR /src
COPY . .
RUN scripts/build-node.sh

FROM ${DOCKER_REGISTRY}/duckietown/dt-ros-commons:${MAJOR}-${ARCH}
COPY crates/duckiebot-ros/ros/duckiebot_odometry /code/duckiebot_odometry
COPY --from=build /src/target/release/duckiebot-node /code/duckiebot_odometry/duckiebot-node
ENV ROS_PACKAGE_PATH=/code:${ROS_PACKAGE_PATH}
CMD ["bash", "-c", "source /opt/ros/noetic/setup.bash && export ROS_PACKAGE_PATH=/code:$ROS_PACKAGE_PATH && exec roslaunch duckiebot_odometry duckiebot_odometry.launch veh:=${VEHICLE_NAME:-duckiebot}"]
