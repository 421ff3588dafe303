"""ament_python package: `colcon build` on a ROS 2 install, or `pip install [-e] .` in a venv.

Runtime dependencies, as ranges (requirements.txt pins the tested set inside them):
`pip install .` alone gives a working install, ROS 2 Jazzy's Python wheels included. The
lower bounds are the tested versions (nothing older is tested); the upper bounds stop at
the next release that may break us: the next minor for ROS Jazzy's own lines (rclpy 7.1,
common_interfaces 5.3: patch releases within a distribution keep API and ABI) and for
numba (0.x: a minor release changes what compiles), the next major elsewhere. colcon on a
ROS install does not read these: rosdep installs the package.xml keys there.
"""
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

# setup.cfg sends the executables to lib/<pkg>/, where `ros2 run` looks (colcon runs
# `setup.py install/develop`).  A wheel build (pip install [-e] .) puts them on the
# environment's PATH instead, as a venv user expects.
WHEEL_BUILD = bool({'bdist_wheel', 'editable_wheel'} & set(sys.argv))

INSTALL_REQUIRES = [
    'ros-jazzy-rclpy[fastrtps]>=7.1.6,<7.2',
    'ros-jazzy-common-interfaces>=5.3.6,<5.4',
    'numpy>=2.4.6,<3',
    'numba>=0.68.1,<0.69',
    'PyYAML>=6.0.4,<7',
    'mcap>=1.6.0,<2',
    'matplotlib>=3.11.2,<4',
    # diffbot study --scheduler/--workers; `dask scheduler` / `dask worker` for a cluster
    'dask[distributed]>=2026.8.0,<2027',
    # the live Foxglove view (foxglove_live, bringup --foxglove): one abi3 wheel, no dependencies
    'foxglove-sdk>=0.30.3,<0.31',
]


class Install(install):
    def finalize_options(self):
        if WHEEL_BUILD:
            self.install_scripts = None  # the default: <prefix>/bin
        super().finalize_options()


PACKAGE = 'diffbot_interception'

EXECUTABLES = {
    'diffbot': 'diffbot_interception.tools.cli:main',
    'bringup': 'diffbot_interception.launch.bringup:main',
    'reference_node': 'diffbot_interception.nodes.reference_node:main',
    'error_transform_node': 'diffbot_interception.nodes.error_transform_node:main',
    'controller_node': 'diffbot_interception.nodes.controller_node:main',
    'plant_node': 'diffbot_interception.nodes.plant_node:main',
    'recorder_node': 'diffbot_interception.nodes.recorder_node:main',
    'excite_node': 'diffbot_interception.nodes.excite_node:main',
    'follow_path_node': 'diffbot_interception.nodes.follow_path_node:main',
    'diffbot_lifecycle': 'diffbot_interception.launch.lifecycle_manager:main',
    'mcap_replay': 'diffbot_interception.nodes.replay:main',
    'foxglove_live': 'diffbot_interception.foxglove.cli:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    # diffbot_interception.testing is the tests' and benchmarks' graph harness (test-only
    # dependencies: psutil, pytest): in the source tree and an editable install, not shipped
    packages=find_packages(exclude=['test', 'benchmarks', 'diffbot_interception.testing']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml', 'README.md']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + PACKAGE + '/config/paths', glob('config/paths/*.csv')),
        ('share/' + PACKAGE + '/config/studies', glob('config/studies/*.yaml')),
    ],
    install_requires=INSTALL_REQUIRES,
    python_requires='>=3.11',
    zip_safe=True,
    maintainer='diffbot_interception developers',
    description='Interception-based trajectory tracking for differential-drive robots',
    license='Apache-2.0',
    cmdclass={'install': Install},
    entry_points={'console_scripts': [f'{k} = {v}' for k, v in EXECUTABLES.items()]},
)
