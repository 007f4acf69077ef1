"""ament_python packaging for strainbeam_ros (follows ros2/examples conventions)."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'strainbeam_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config', 'cases'),
            sorted(glob(os.path.join('config', 'cases', '*.yaml')))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='strainbeam developers',
    maintainer_email='dev@strainbeam.invalid',
    description='Strain-based nonlinear beam simulator with a ROS 2 interface',
    license='MIT',
    python_requires='>=3.11',
    entry_points={
        'console_scripts': [
            'strainbeam = strainbeam_ros.cli:main',
            'solver_node = strainbeam_ros.ros.solver_node:main',
            'aero_node = strainbeam_ros.ros.aero_node:main',
            'controller_node = strainbeam_ros.ros.controller_node:main',
            'recorder_node = strainbeam_ros.ros.recorder_node:main',
            'replay_node = strainbeam_ros.ros.replay_node:main',
            'rerun_bridge = strainbeam_ros.ros.rerun_bridge:main',
        ],
    },
)
