"""One status model for every run of dynamics (semiquad.status)."""

from __future__ import annotations

import typing

import pytest

from semiquad.control.closed_loop import ClosedLoopRun
from semiquad.status import STATUSES, Where, check_status
from semiquad.vhc.ideal_tracking import IdealTracking
from semiquad.walk.records import WalkResult


def test_where_reads_as_people_count_steps_from_one():
    assert str(Where(t=1.23456, step=0, segment="C1")) == "step 1, segment C1, t = 1.235 s"
    assert str(Where(step=4)) == "step 5" and str(Where()) == ""
    assert Where(t=2.0, step=3).to_dict() == {"t": 2.0, "step": 3, "segment": None}


def test_an_unknown_status_is_refused_and_the_results_share_the_literal():
    with pytest.raises(ValueError, match=r"status: expected one of \('ok', 'cancelled'"):
        check_status("fake")
    assert check_status("slipped") == "slipped"
    for cls in (WalkResult, ClosedLoopRun):
        hints = typing.get_type_hints(cls)
        assert typing.get_args(hints["status"]) == STATUSES, cls
        assert hints["where"] is Where and hints["reason"] is str
    assert typing.get_args(typing.get_type_hints(IdealTracking.status.fget)["return"]) == STATUSES
