"""Bland–Altman agreement between a measurement and a reference (the paper's Fig. 7).

For pairs ``(reference_i, measured_i)``: differences ``d_i = measured_i - reference_i`` and means
``m_i = (measured_i + reference_i) / 2``.

- bias ``d̄ = mean(d)``, standard deviation ``s = std(d, ddof=1)``;
- 95 % limits of agreement ``d̄ ± 1.96 s``;
- confidence intervals (Bland & Altman 1986/1999): bias ``d̄ ± t(0.975, n-1) · s / √n``; each limit
  ``± t(0.975, n-1) · s · √(1/n + 1.96² / (2 (n - 1)))``.

Pure numpy/scipy; plotting is in :mod:`lasertherm.report.agreement_plot`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from lasertherm.errors import InputError

Z95 = 1.959963984540054

#: Default distance bands (metres) for the error table: edges of the reference value.
DEFAULT_BANDS: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 7.0, 10.5)


@dataclass(frozen=True)
class BandStats:
    """Differences of the pairs whose reference lies in ``[low, high)``, units of the input."""

    low: float
    high: float
    n: int
    bias: float
    sd: float
    mean_abs: float
    max_abs: float


@dataclass(frozen=True)
class Agreement:
    """The Bland–Altman summary. Units are those of the input (metres for ranges)."""

    n: int
    bias: float
    sd: float
    loa_low: float
    loa_high: float
    bias_ci: tuple[float, float]
    loa_low_ci: tuple[float, float]
    loa_high_ci: tuple[float, float]
    rmse: float
    max_abs: float
    bands: list[BandStats] = field(default_factory=list)
    reference_name: str = "reference"
    measured_name: str = "measured"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bias_ci"] = list(self.bias_ci)
        d["loa_low_ci"] = list(self.loa_low_ci)
        d["loa_high_ci"] = list(self.loa_high_ci)
        return d


def bland_altman(
    reference: npt.ArrayLike,
    measured: npt.ArrayLike,
    bands: Sequence[float] = DEFAULT_BANDS,
    reference_name: str = "reference",
    measured_name: str = "measured",
) -> Agreement:
    """Agreement of ``measured`` with ``reference`` (1-D, same length; pairs with a NaN are dropped).

    Raises :class:`InputError` when fewer than 3 complete pairs remain.
    """
    ref = np.asarray(reference, dtype=np.float64).ravel()
    mea = np.asarray(measured, dtype=np.float64).ravel()
    if ref.shape != mea.shape:
        raise InputError(f"reference has {ref.size} values but measured has {mea.size}")
    ok = np.isfinite(ref) & np.isfinite(mea)
    ref, mea = ref[ok], mea[ok]
    n = int(ref.size)
    if n < 3:
        raise InputError(f"agreement needs at least 3 complete pairs, got {n}")
    if max(float(np.max(np.abs(ref))), float(np.max(np.abs(mea)))) > 1e100:
        raise InputError("agreement values beyond 1e100 are not measurements (their squares overflow)")
    d = mea - ref
    bias = float(np.mean(d))
    sd = float(np.std(d, ddof=1))
    t = float(stats.t.ppf(0.975, n - 1))
    se_bias = sd / np.sqrt(n)
    se_loa = sd * np.sqrt(1.0 / n + Z95**2 / (2.0 * (n - 1)))
    lo, hi = bias - Z95 * sd, bias + Z95 * sd
    band_stats: list[BandStats] = []
    edges = list(bands)
    for a, b in itertools.pairwise(edges):
        sel = (ref >= a) & (ref < b)
        k = int(np.count_nonzero(sel))
        if k == 0:
            continue
        db = d[sel]
        band_stats.append(
            BandStats(
                float(a),
                float(b),
                k,
                float(np.mean(db)),
                float(np.std(db, ddof=1)) if k > 1 else 0.0,
                float(np.mean(np.abs(db))),
                float(np.max(np.abs(db))),
            )
        )
    return Agreement(
        n=n,
        bias=bias,
        sd=sd,
        loa_low=lo,
        loa_high=hi,
        bias_ci=(bias - t * se_bias, bias + t * se_bias),
        loa_low_ci=(lo - t * se_loa, lo + t * se_loa),
        loa_high_ci=(hi - t * se_loa, hi + t * se_loa),
        rmse=float(np.sqrt(np.mean(d * d))),
        max_abs=float(np.max(np.abs(d))),
        bands=band_stats,
        reference_name=reference_name,
        measured_name=measured_name,
    )


def format_agreement(a: Agreement, unit: str = "m", scale: float = 100.0, shown_unit: str = "cm") -> str:
    """A short human summary (values scaled, e.g. metres shown in cm)."""

    def f(x: float) -> str:
        return f"{x * scale:+.2f}"

    lines = [
        f"Bland–Altman: {a.measured_name} vs {a.reference_name}, n = {a.n} (differences in {shown_unit})",
        f"  bias      {f(a.bias)}  (95 % CI {f(a.bias_ci[0])} .. {f(a.bias_ci[1])})",
        f"  sd        {a.sd * scale:.2f}",
        f"  LoA low   {f(a.loa_low)}  (95 % CI {f(a.loa_low_ci[0])} .. {f(a.loa_low_ci[1])})",
        f"  LoA high  {f(a.loa_high)}  (95 % CI {f(a.loa_high_ci[0])} .. {f(a.loa_high_ci[1])})",
        f"  RMSE      {a.rmse * scale:.2f}   max |d| {a.max_abs * scale:.2f}",
    ]
    if a.bands:
        lines.append(f"  band [{unit}]     n     bias     sd   mean|d|  max|d|")
        for b in a.bands:
            lines.append(
                f"  {b.low:4.1f}-{b.high:<5.1f} {b.n:6d} {f(b.bias):>8} {b.sd * scale:6.2f} "
                f"{b.mean_abs * scale:8.2f} {b.max_abs * scale:7.2f}"
            )
    return "\n".join(lines)
