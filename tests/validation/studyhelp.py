"""Helpers of the study tests: this project's values from the quick run of every study."""
from __future__ import annotations


def value(studies: dict, study: str, key: str):
    """This project's value of the published quantity ``key`` of ``study`` (asserts it was computed)."""
    summary = studies[study]
    v = summary["report"].values.get(key)
    failed = [r.get("message") for r in summary["ctx"].rows if r.get("status") != "ok"]
    assert v is not None and v.value is not None, f"{study}: {key} not computed (failed points: {failed})"
    return v


def holds(studies: dict, study: str, key: str) -> bool:
    """The trend sentence ``key`` of ``study`` agrees on the quick grid: it holds, is not decided by
    differences below its noise threshold, and holds under every reading of its band (the report's verdict)."""
    from twin.studies.report import judge

    v = value(studies, study, key)
    assert isinstance(v.value, bool), f"{study}: {key} is not a trend sentence ({v.value!r})"
    published = next(p for p in studies[study]["spec"].published if p.id == key)
    return judge(published, v)[0] == "agrees"
