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
    """The trend sentence ``key`` of ``study`` holds on the quick grid (the report's own evaluation)."""
    v = value(studies, study, key)
    assert isinstance(v.value, bool), f"{study}: {key} is not a trend sentence ({v.value!r})"
    return v.value
