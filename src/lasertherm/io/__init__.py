"""Files and recordings: ROS 1 / ROS 2 bags (:mod:`.bags`, :mod:`.recording`), camera / extrinsics / target
YAML, image folders, TF text exports, MCAP output, simulated sessions on disk, atomic writes.

Imports nothing from report, ros or cli. The submodules are not imported by this package.
"""

__all__ = [
    "atomic_output",
    "bag_messages",
    "bag_writer",
    "bags",
    "camera_yaml",
    "carmen",
    "extrinsics_yaml",
    "files",
    "image_headers",
    "images",
    "mcap_out",
    "mcap_salvage",
    "output_targets",
    "recording",
    "ros1_salvage",
    "ros2_salvage",
    "ros2_salvage_types",
    "sessions",
    "sqlite_salvage",
    "target_yaml",
    "tf_export",
    "yaml_input",
]
