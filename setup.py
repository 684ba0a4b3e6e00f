"""ament_python packaging for drillstring_vibration (built with colcon)."""
from glob import glob

from setuptools import setup

package_name = 'drillstring_vibration'

setup(
    name=package_name,
    version='0.1.0',
    packages=['drillstring_sim', 'drillstring_sim.torsion', 'drillstring_analysis', 'drillstring_analysis.data_chaos'],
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
            'modes = drillstring_sim.modes:main',
            'simulate = drillstring_sim.simulate:main',
            'lyapunov = drillstring_analysis.lyapunov:main',
            'bifurcation = drillstring_analysis.bifurcation_cli:main',
            'data_chaos = drillstring_analysis.data_chaos.cli:main',
            'sim_node = drillstring_sim.sim_node:main',
            'analysis_node = drillstring_analysis.analysis_node:main',
            'bringup = drillstring_sim.bringup:main',
            'mcap_recorder = drillstring_analysis.mcap_recorder:main',
            'replay = drillstring_analysis.replay:main',
            'sweep = drillstring_analysis.sweep:main',
            'reproduce = drillstring_analysis.reproduce:main',
        ],
    },
)
