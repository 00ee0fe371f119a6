"""The report of a study file without a module of its own (a user's study): verdicts from metric columns.

A ``[[published]]`` entry whose ``id`` is a metric of the study is judged on
that metric at the study's first successful point; there are no figures.
"""
from __future__ import annotations

from .report import Report, Value

__all__ = ["METRICS", "SENSITIVITY_METRICS", "report"]

METRICS: dict = {}
SENSITIVITY_METRICS: tuple = ()


def report(ctx) -> Report:
    rep = Report()
    rows = ctx.ok_rows()
    if rows:
        for p in ctx.spec.published:
            if p.id in ctx.spec.metrics and p.id in rows[0]:
                rep.values[p.id] = Value(float(rows[0][p.id]))
    return rep
