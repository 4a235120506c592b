"""Evaluation against a reference: Bland–Altman agreement, calibration error against a truth."""

from lasertherm.evaluation.agreement import Agreement, BandStats, bland_altman, format_agreement

__all__ = ["Agreement", "BandStats", "bland_altman", "format_agreement"]
