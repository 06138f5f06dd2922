"""Build script of the ament_python package smnac_ros (pip and colcon alike)."""

from glob import glob

from setuptools import find_namespace_packages
from setuptools import setup

package_name = 'smnac_ros'

setup(
    name=package_name,
    version='0.1.0',
    # Namespace-aware so that a sub-package without __init__.py is still installed.
    packages=find_namespace_packages(include=['smnac_ros', 'smnac_ros.*'],
                                     exclude=['*.__pycache__']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE']),
        ('share/' + package_name + '/config',
         sorted(glob('config/*.yaml')) + sorted(glob('config/*.xml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    python_requires='>=3.11',
    # apsw: smnac_ros.bag.errors catches the errors of rosbags' sqlite3 reader, which are apsw's
    install_requires=['setuptools', 'numpy', 'pyyaml', 'rosbags', 'apsw', 'matplotlib', 'mcap'],
    # the SMNAC's laws compiled (smnac_ros.core.smnac.backend); without numba, Python runs them
    extras_require={'compiled': ['numba'], 'mujoco': ['mujoco']},
    zip_safe=True,
    maintainer='smnac_ros maintainers',
    maintainer_email='smnac-ros@example.com',
    description='Sliding mode neuro-adaptive control (SMNAC) of a Pioneer-style robot on ROS 2.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'pioneer_sim = smnac_ros.nodes.pioneer_sim:main',
            'reference_publisher = smnac_ros.nodes.reference_publisher:main',
            'path_reference = smnac_ros.nodes.path_reference:main',
            'kinematic_controller = smnac_ros.nodes.kinematic_controller:main',
            'smnac_controller = smnac_ros.nodes.smnac_controller:main',
            'controllers = smnac_ros.nodes.controllers:main',
            'bag_recorder = smnac_ros.nodes.bag_recorder:main',
            'bag_player = smnac_ros.nodes.bag_player:main',
            'smnac = smnac_ros.cli:main',
        ],
    },
)
