from setuptools import find_packages, setup

package_name = "wow_orin_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    entry_points={
        "console_scripts": [
            "record = wow_orin_bag.entry:record",
            "replay = wow_orin_bag.entry:replay",
            "info = wow_orin_bag.entry:info",
            "wow-orin-bag = wow_orin_bag.entry:wow_orin_bag",
        ],
    },
)
