from setuptools import find_packages, setup

package_name = "nash_cl_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"nash_cl_ros.graph": ["fastdds_profiles.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="nash_cl",
    maintainer_email="nash_cl@example.com",
    description="Online learning of Nash policies for N-player differential games as a ROS 2 node graph.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant = nash_cl_ros.graph.plant_node:main",
            "player = nash_cl_ros.graph.player_node:main",
            "coordinator = nash_cl_ros.graph.coordinator_node:main",
            "robot_bridge = nash_cl_ros.robot.robot_bridge_node:main",
            "mujoco_robot = nash_cl_ros.robot.mujoco_robot_node:main",
            "recorder = nash_cl_ros.recording.recorder_node:main",
            "replay = nash_cl_ros.recording.replay_node:main",
            "host = nash_cl_ros.graph.process:main",
        ],
    },
)
