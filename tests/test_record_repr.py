"""A Record prints as one line, not as its arrays and figure bytes."""

import tbexp


def test_record_repr_is_one_summary_line():
    rec = tbexp.simulate("case2", 11.2, duration=20)
    text = repr(rec)
    assert "\n" not in text and len(text) < 400
    assert text.startswith("Record(4801 samples, 240 Hz, 20 s, source='simulated'")
    assert f"{len(rec.events)} events" in text and "model=PendulumModel" in text
