"""The studio re-sends only the charts whose data changed (issue 14): messages counted as viser
queues them for the page."""

from __future__ import annotations

import contextlib
import threading
from collections import Counter

import pytest

import semiquad as sq
from semiquad.vhc.gaitfile import load_gait
from studio import chart_wire
from studio.app import Studio

TIMEOUT = 120.0


@pytest.fixture(scope="module")
def studio():
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=None, coalesce=0.0, with_controller=False)
    assert s.wait_idle(TIMEOUT)
    yield s
    s.close()


@contextlib.contextmanager
def chart_messages(s: Studio):
    """Counts of the chart updates (by chart name) queued for the page while the block runs."""
    api = s.server.gui._websock_interface
    names = {h._impl.uuid: name for name, h in s.gui_plots.charts.items()}
    sent: Counter[str] = Counter()
    lock = threading.Lock()
    original = api.queue_message

    def spy(message):
        uuid = getattr(message, "uuid", None)
        if uuid in names and hasattr(message, "updates"):
            with lock:
                sent[names[uuid]] += 1
        return original(message)

    api.queue_message = spy
    try:
        yield sent
    finally:
        api.queue_message = original


def edit(s: Studio, key: str, value) -> None:
    s.edit(key, value)
    assert s.wait_idle(TIMEOUT)
    assert s.published == s.state.revision and not s.stale


def test_an_edit_that_changes_no_chart_sends_none(studio):
    before = studio.good
    with chart_messages(studio) as sent:
        edit(studio, "Q", 2.0 * studio.state.design.Q)  # the controller's weight: no fast chart changes
    assert studio.good is not before  # it was recomputed and published ...
    assert sum(sent.values()) == 0, sent  # ... and nothing went to the page


def test_mu_resends_only_the_friction_chart(studio):
    with chart_messages(studio) as sent:
        edit(studio, "mu", studio.state.design.mu + 0.05)
    assert set(sent) == {"friction"}, sent


def test_a_set_edit_resends_what_depends_on_it(studio):
    key = "C1.phi0.0"
    with chart_messages(studio) as sent:
        edit(studio, key, studio.state.design.value(key) + 0.002)
    assert {"portrait", "alpha", "beta", "gamma", "forces", "friction", "torques", "swing"} <= set(sent), sent
    assert "convergence" not in sent


def test_chart_data_fast_path_sends_what_the_public_assignment_sends(studio):
    """studio.chart_wire.set_data against ``handle.data = ...`` on a second chart: the same message
    (float64 copies, equal values, NaN kept), the same props, and no alias of the caller's arrays."""
    import numpy as np

    from studio import chart_wire

    gui = studio.server.gui
    series = ({"label": "x"}, {"label": "y"})
    a, b = gui.add_uplot((np.zeros(2), np.zeros(2)), series), gui.add_uplot((np.zeros(2), np.zeros(2)), series)
    x = np.linspace(0.0, 1.0, 7)
    y = np.where(x > 0.5, np.nan, x**2).astype(np.float32)  # another dtype, and NaN gaps
    api = gui._websock_interface
    queued = []
    original = api.queue_message
    api.queue_message = lambda m: queued.append(m) or original(m)
    try:
        chart_wire.set_data(a, (x, y))
        b.data = (x, y)
    finally:
        api.queue_message = original
    (ma,), (mb,) = ([m for m in queued if getattr(m, "uuid", None) == h._impl.uuid] for h in (a, b))
    assert type(ma) is type(mb) and set(ma.updates) == set(mb.updates) == {"data"}
    for sent, ref in ((ma.updates["data"], mb.updates["data"]), (a.data, b.data)):
        assert len(sent) == len(ref) == 2
        for u, v in zip(sent, ref):
            assert u.dtype == v.dtype == np.float64
            np.testing.assert_array_equal(u, v)
    assert not any(np.shares_memory(u, w) for u in a.data for w in (x, y))
    x[0] = 99.0  # the caller's array changes afterwards: what was sent does not
    assert ma.updates["data"][0][0] == 0.0
    a.remove()
    b.remove()
    with pytest.raises(RuntimeError):  # a removed chart: the public path's refusal
        chart_wire.set_data(a, (x, y))


def test_chart_scales_fast_path_sends_what_the_public_assignment_sends(studio):
    """studio.chart_wire.set_scales against ``handle.scales = ...`` on a second chart: the same
    message and the same props; a removed chart is refused as by the public path."""
    import numpy as np

    gui = studio.server.gui
    series = ({"label": "x"}, {"label": "y"})
    a, b = gui.add_uplot((np.zeros(2), np.zeros(2)), series), gui.add_uplot((np.zeros(2), np.zeros(2)), series)
    scales = {"x": {"time": False, "auto": False, "range": [2.74, 2.96]}, "y": {"auto": False, "range": [-1.0, 1.0]}}
    api = gui._websock_interface
    queued = []
    original = api.queue_message
    api.queue_message = lambda m: queued.append(m) or original(m)
    try:
        chart_wire.set_scales(a, scales)
        b.scales = scales
    finally:
        api.queue_message = original
    (ma,), (mb,) = ([m for m in queued if getattr(m, "uuid", None) == h._impl.uuid] for h in (a, b))
    assert type(ma) is type(mb) and ma.updates == mb.updates == {"scales": scales}
    assert a.scales == b.scales == scales
    a.remove()
    b.remove()
    with pytest.raises(RuntimeError):
        chart_wire.set_scales(a, scales)


def test_plain_prop_fast_path_sends_what_the_public_assignment_sends(studio):
    """studio.chart_wire.set_plain against the public assignment on two HTML handles: the same
    messages for new content and visibility, none for an equal value, the public path for a
    property with a setter (an input's value)."""
    gui = studio.server.gui
    a, b = gui.add_html("<b>x</b>"), gui.add_html("<b>x</b>")
    api = gui._websock_interface
    queued = []
    original = api.queue_message
    api.queue_message = lambda m: queued.append(m) or original(m)
    try:
        for h, fast in ((a, True), (b, False)):
            for name, value in (("content", "<i>y</i>"), ("content", "<i>y</i>"), ("visible", False)):
                if fast:
                    chart_wire.set_plain(h, name, value)
                else:
                    setattr(h, name, value)
    finally:
        api.queue_message = original
    ma, mb = ([m for m in queued if getattr(m, "uuid", None) == h._impl.uuid] for h in (a, b))
    assert [type(m) for m in ma] == [type(m) for m in mb] and [m.updates for m in ma] == [m.updates for m in mb]
    assert [m.updates for m in ma] == [{"content": "<i>y</i>"}, {"visible": False}]
    assert (a.content, a.visible) == (b.content, b.visible) == ("<i>y</i>", False)
    s = gui.add_slider("s", min=0.0, max=1.0, step=0.1, initial_value=0.2)
    chart_wire.set_plain(s, "value", 0.5)
    assert s.value == 0.5
    for h in (a, b, s):
        h.remove()


def test_numbers_that_round_to_zero_print_without_a_sign():
    from studio.panels import signed

    assert signed(-0.04, 1) == "0.0" and signed(-0.06, 1) == "-0.1" and signed(2.25, 1) == "2.2"


def test_the_walk_chart_has_one_unit_per_axis_and_the_nominals_inside_them():
    """Step length [cm] on the left axis, single-support time [s] on the right: each series on its
    unit's scale, each scale's range holding the measured and the nominal values (the nominal line is
    drawn, not on the frame), and no walk: two empty points, never the last walk's steps."""
    import numpy as np

    from studio import plots

    rows = [{"step_length": 0.0762 + 1e-4 * i, "nominal_step_length": 0.07646,
             "single_support_time": 2.6 + 0.1 * i, "nominal_single_support_time": 2.39} for i in range(3)]
    pd = plots.walk_steps(rows)
    scale = {s["label"]: s.get("scale") for s in pd.series[1:]}
    assert scale == {"step length [cm]": "y", "nominal [cm]": "y", "single support [s] (right axis)": "T",
                     "nominal [s]": "T"}
    lo, hi = pd.scales["y"]["range"]
    assert lo < 7.62 and 7.646 < hi and hi - lo < 1.0  # cm, tight around the lengths
    lo, hi = pd.scales["T"]["range"]
    assert lo <= 2.39 and 2.8 <= hi
    empty = plots.walk_steps([])
    assert empty.series == pd.series and np.all(np.isnan(np.concatenate(empty.data[1:])))
