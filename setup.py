"""ament_python package: `colcon build` on a ROS 2 install, or `pip install -e .` in a venv."""
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

# setup.cfg sends the executables to lib/<pkg>/, where `ros2 run` looks (colcon runs
# `setup.py install/develop`).  A wheel build (pip install [-e] .) puts them on the
# environment's PATH instead, as a venv user expects.
WHEEL_BUILD = bool({'bdist_wheel', 'editable_wheel'} & set(sys.argv))


class Install(install):
    def finalize_options(self):
        if WHEEL_BUILD:
            self.install_scripts = None  # the default: <prefix>/bin
        super().finalize_options()


PACKAGE = 'diffbot_interception'

EXECUTABLES = {
    'diffbot': 'diffbot_interception.tools.cli:main',
    'bringup': 'diffbot_interception.bringup:main',
    'reference_node': 'diffbot_interception.nodes.reference_node:main',
    'error_transform_node': 'diffbot_interception.nodes.error_transform_node:main',
    'controller_node': 'diffbot_interception.nodes.controller_node:main',
    'plant_node': 'diffbot_interception.nodes.plant_node:main',
    'recorder_node': 'diffbot_interception.nodes.recorder_node:main',
    'excite_node': 'diffbot_interception.nodes.excite_node:main',
    'mcap_replay': 'diffbot_interception.tools.replay:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'benchmarks']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml', 'README.md']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='diffbot_interception developers',
    description='Interception-based trajectory tracking for differential-drive robots',
    license='Apache-2.0',
    tests_require=['pytest'],
    cmdclass={'install': Install},
    entry_points={'console_scripts': [f'{k} = {v}' for k, v in EXECUTABLES.items()]},
)
