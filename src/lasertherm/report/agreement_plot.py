"""The Bland–Altman plot: difference against mean, bias and limits of agreement with their CIs."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from lasertherm.evaluation.agreement import Agreement


def plot_format(path: str | os.PathLike[str]) -> str:
    """The matplotlib format of ``path``'s suffix (``png`` if it has none); :class:`InputError` for a suffix
    matplotlib cannot write."""
    from lasertherm.errors import InputError

    suffix = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if not suffix:
        return "png"
    supported = plt.figure().canvas.get_supported_filetypes()
    plt.close("all")
    if suffix not in supported:
        raise InputError(
            f"cannot write a plot as {str(path)!r}: .{suffix} is not a picture format; use one of "
            + ", ".join(f".{k}" for k in sorted(supported))
        )
    return suffix


def plot_agreement(
    reference: npt.ArrayLike,
    measured: npt.ArrayLike,
    agreement: Agreement,
    path: str | os.PathLike[str],
    scale: float = 100.0,
    unit: str = "cm",
    title: str | None = None,
) -> None:
    """Write the Bland–Altman plot to ``path`` in the format its suffix names (``.png``, ``.pdf``, ``.svg``,
    ...; :func:`plot_format`); differences scaled by ``scale`` into ``unit``."""
    from lasertherm.io.files import atomic_write

    fmt = plot_format(path)
    ref = np.asarray(reference, dtype=np.float64)
    mea = np.asarray(measured, dtype=np.float64)
    ok = np.isfinite(ref) & np.isfinite(mea)
    ref, mea = ref[ok], mea[ok]
    mean = (ref + mea) / 2.0
    diff = (mea - ref) * scale
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=110)
    ax.scatter(mean, diff, s=9, alpha=0.5, color="#1f77b4", edgecolors="none", label="pairs")
    xmin, xmax = float(mean.min()), float(mean.max())
    pad = 0.03 * (xmax - xmin + 1e-9)
    for value, ci, label, color in (
        (agreement.bias, agreement.bias_ci, "bias", "#d62728"),
        (agreement.loa_low, agreement.loa_low_ci, "−1.96 sd", "#555555"),
        (agreement.loa_high, agreement.loa_high_ci, "+1.96 sd", "#555555"),
    ):
        ax.axhline(value * scale, color=color, lw=1.4, ls="-" if label == "bias" else "--")
        ax.axhspan(ci[0] * scale, ci[1] * scale, color=color, alpha=0.08, lw=0)
        ax.text(
            1.01,
            value * scale,
            f"{label}\n{value * scale:+.2f} {unit}",
            transform=ax.get_yaxis_transform(),
            va="center",
            ha="left",
            fontsize=8,
            color=color,
            clip_on=False,
        )
    ax.axhline(0.0, color="black", lw=0.6, alpha=0.4)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_xlabel(f"mean of {agreement.measured_name} and {agreement.reference_name} [m]")
    ax.set_ylabel(f"{agreement.measured_name} − {agreement.reference_name} [{unit}]")
    ax.set_title(title or f"Bland–Altman, n = {agreement.n}")
    ax.grid(alpha=0.25)
    fig.tight_layout(rect=(0.0, 0.0, 0.87, 1.0))
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt)
    plt.close(fig)
