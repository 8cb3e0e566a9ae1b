from glob import glob

from setuptools import find_packages, setup

package_name = "irldc_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={"irldc_core": ["domains/data/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/domains", glob("irldc_core/domains/data/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IRLDC team",
    maintainer_email="team@irldc.dev",
    description="IRLDC: IRL from demonstrations and critiques (pure Python library).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "irldc-teach = irldc_core.cli:teach_main",
            "irldc-experiment = irldc_core.experiments.cli:main",
            "irldc-highway = irldc_core.domains.highway_cli:main",
        ],
    },
)
