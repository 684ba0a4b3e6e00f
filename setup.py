"""ament_python packaging for drillstring_vibration (built with colcon)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'drillstring_vibration'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['drillstring_sim', 'drillstring_sim.*', 'drillstring_analysis', 'drillstring_analysis.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         sorted(glob('config/*.xml') + glob('config/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Drillstring Vibration Developers',
    maintainer_email='drillstring-dev@example.com',
    description='Drill-string vibration simulation and analysis (ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'modes = drillstring_sim.cli.modes:main',
            'simulate = drillstring_sim.cli.simulate:main',
            'lyapunov = drillstring_analysis.cli.lyapunov:main',
            'bifurcation = drillstring_analysis.cli.bifurcation:main',
            'data_chaos = drillstring_analysis.cli.data_chaos:main',
            'sim_node = drillstring_sim.ros.sim_node:main',
            'analysis_node = drillstring_analysis.ros.analysis_node:main',
            'bringup = drillstring_analysis.ros.bringup:main',
            'mcap_recorder = drillstring_analysis.ros.recorder_node:main',
            'replay = drillstring_analysis.recording.replay:main',
            'sweep = drillstring_analysis.studies.sweep:main',
            'reproduce = drillstring_analysis.studies.reproduce:main',
        ],
    },
)
