"""Evaluation against a reference: Bland–Altman agreement, calibration error against a truth."""
