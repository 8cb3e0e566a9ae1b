from glob import glob

from setuptools import find_packages, setup

package_name = "epuck_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
        ("share/" + package_name + "/arenas", glob("arenas/*.yaml")),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/models", glob("models/*.npz") + glob("models/*.csv") + glob("models/*.md")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IRLDC team",
    maintainer_email="team@irldc.dev",
    description="pybullet e-puck simulation and its overhead camera for IRLDC (the tracker is irldc_ros's).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim = epuck_sim.sim_node:main",
            "collect_transitions = epuck_sim.collect_node:main",
        ],
    },
)
