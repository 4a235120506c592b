"""Evaluation against a reference: Bland–Altman agreement, persons in smoke against the simulator's truth."""

from lasertherm.evaluation.agreement import Agreement, BandStats, bland_altman, format_agreement
from lasertherm.evaluation.smoke import SmokeTally, score_smoke, score_smoke_frame

__all__ = [
    "Agreement",
    "BandStats",
    "SmokeTally",
    "bland_altman",
    "format_agreement",
    "score_smoke",
    "score_smoke_frame",
]
