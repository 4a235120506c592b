"""The ``lasertherm`` command line: :mod:`.main` and one thin module per command (``add_parser`` + ``run``).

The submodules are not imported by this package.
"""

__all__ = [
    "agreement",
    "calibrate_extrinsics",
    "calibrate_intrinsics",
    "demo",
    "export_tf",
    "fuse",
    "info",
    "main",
    "ros1_node",
    "simulate",
    "solve_pnp",
]
