"""The ``lasertherm`` command line: :mod:`.main` and one thin module per command (``add_parser`` + ``run``).

The submodules are not imported by this package. Signals while the command starts: ``lasertherm._startup``
(imported first by the package); in ``main()``: :mod:`lasertherm.cli.interrupts`.
"""

__all__ = [
    "agreement",
    "calibrate_extrinsics",
    "calibrate_intrinsics",
    "demo",
    "export_tf",
    "fuse",
    "info",
    "interrupts",
    "main",
    "options",
    "ros1_node",
    "simulate",
    "solve_pnp",
]
