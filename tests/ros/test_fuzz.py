"""Property-based slice of the fuzzer (tools/fuzz.py): for any seed and count, bad CDR messages fed through
RefinerPipeline.feed_cdr never raise or stall, each one of a kind that must be refused is counted under
its kind and warned about once per kind, and the good frames' people equal the clean run's. Hypothesis
is derandomised with a bounded example count, so CI runs the same slice every time (about 20 s)."""
from __future__ import annotations

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from avatarpose_ros.tools import fuzz as fuzzer  # noqa: E402


@pytest.fixture(scope="module")
def capture(sample_bag):
    return fuzzer.load_clean(sample_bag, frames=6)


def _check(report: dict) -> None:
    assert report["uncounted"] == {}, report["uncounted"]
    assert report["good_frames_equal"] == report["good_frames"] == report["clean_frames_published"], report
    assert report["bad_frames_as_reference"] == report["bad_frames_sent"], report
    assert report["kinds_warned_once"], report["problems"]
    assert report["slowest_feed_s"] < 2.0


@settings(max_examples=6, derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**16), messages=st.integers(20, 200), passes=st.integers(1, 2))
def test_bad_messages_are_counted_and_the_good_frames_come_out_as_in_the_clean_run(capture, seed, messages, passes):
    report = fuzzer.fuzz(messages, seed=seed, passes=passes, capture=capture)
    assert report["messages"] == messages
    _check(report)


def test_every_kind_of_bad_message_is_sent_and_lands_in_its_counter(capture):
    report = fuzzer.fuzz(900, seed=3, passes=2, capture=capture)
    _check(report)
    assert set(report["mutations"]) == {m.name for m in fuzzer.STRAY + fuzzer.FRAME}
    kinds = {key.split(": ", 1)[1] for key in report["problems"]}
    assert {"undecodable", "bad stamp", "stamp jump", "bad", "unreachable frame", "changed", "decode", "size",
            "non-finite", "too many people"} <= kinds, kinds
    assert report["bad_frames_processed"] >= report["bad_frames_sent"] // 2


def test_the_fuzz_module_prints_json_last(capture, capsys, monkeypatch):
    monkeypatch.setattr(fuzzer, "load_clean", lambda bag, frames=None: capture)
    assert fuzzer.main(["--messages", "60", "--seed", "1"]) == 0
    import json
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["ok"] and report["messages"] == 60
