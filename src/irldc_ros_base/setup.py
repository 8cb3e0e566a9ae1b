from setuptools import find_packages, setup

package_name = "irldc_ros_base"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IRLDC team",
    maintainer_email="team@irldc.dev",
    description="ROS 2 plumbing shared by every IRLDC node: topics, parameters, diagnostics, node main.",
    license="Apache-2.0",
)
