from glob import glob

from setuptools import find_packages, setup

package_name = "irldc_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"irldc_ros": ["web/*.html", "web/*.js", "web/*.css"]},     # teach_web's page
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IRLDC team",
    maintainer_email="team@irldc.dev",
    description="ROS 2 nodes for IRLDC teaching sessions.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "learner = irldc_ros.learner:main",
            "reward_estimator = irldc_ros.reward_estimator:main",
            "simulated_teacher = irldc_ros.simulated_teacher:main",
            "teleop_key = irldc_ros.teleop_key:main",
            "teach_web = irldc_ros.teach_web:main",
            "recorder = irldc_ros.recorder:main",
            "player = irldc_ros.player:main",
            "irldc-session = irldc_ros.session:main",
            "irldc-replay = irldc_ros.replay:main",
            "tracker = irldc_ros.epuck.tracker_node:main",
        ],
    },
)
