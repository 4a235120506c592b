"""lasertherm: fuse a 2D laser scanner with a thermal camera.

Subpackages, one concern each (algorithms never import IO, plotting or ROS):

- ``geometry``    rigid transforms and camera models
- ``calibration`` intrinsic and extrinsic calibration, the V target
- ``fusion``      beam projection, temperature per beam, persons, hottest object
- ``sim``         ground-truth simulator of the laser / thermal / NoIR rig
- ``io``          ROS bags, camera YAML, image folders, atomic file output
- ``report``      figures and the HTML report
- ``ros``         the live ROS 1 node and TF exports
- ``cli``         the ``lasertherm`` command line (thin wrappers)

See docs/conventions.md for frames, units and names.
"""

__version__ = "0.1.0"
