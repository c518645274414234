"""Issue 21 for the bag tools: SIGINT or SIGTERM at start-up (right after the entry point
held signals, during the heavy imports), shortly after, and while busy ends record and
replay with exit code 0 and no traceback, and a recording stopped at any of these moments
is a complete bag (summary written, readable without --recover)."""

from __future__ import annotations

import re
import signal
import time

import pytest
from bag_util import BIN, Proc, cli, good_bag, publisher, record, signals_held

from wow_orin_bag.bag_reader import Bag

SIGNALS = [signal.SIGINT, signal.SIGTERM]
MOMENTS = ["start-up", "shortly after", "while busy"]


def _clean_exit(proc: Proc, sig: int) -> str:
    rc = proc.stop(sig, timeout=120)  # a signal held in the imports acts after them: a minute under load
    text = proc.text()
    assert "Traceback" not in text and "RCLError" not in text, text
    assert rc == 0, f"exit {rc}:\n{text}"
    return text


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("moment", MOMENTS)
def test_record_signal_at_any_moment_finalises_the_bag(ros_env, tmp_path, moment, sig):
    out = tmp_path / "bag"
    rec = record(["-o", str(out), "--all", "--chunk-interval", "0.2"], ros_env, tmp_path)
    pub = None
    try:
        if moment == "start-up":
            signals_held(rec.p.pid)
        elif moment == "shortly after":
            rec.wait_text("recording to")
        else:
            pub = publisher(["--count", "2000", "--rate", "500", "--timeout", "30"], ros_env, tmp_path)
            deadline = time.monotonic() + 30  # mid-stream: the publisher sends for 4 s
            while not re.search(r"recording bag: [1-9]\d* msgs", rec.text()):
                assert time.monotonic() < deadline and rec.p.poll() is None, rec.text()
                time.sleep(0.05)
        text = _clean_exit(rec, sig)
    finally:
        rec.kill()
        if pub is not None:
            pub.kill()
    if not out.exists():  # stopped before the bag was created: nothing to check
        assert moment == "start-up", text
        return
    bag = Bag(out)  # complete: no --recover needed
    assert bag.complete
    info = bag.info()
    if moment == "while busy":
        assert info.count > 0 and f"Recorded {out}: {info.count} messages" in text, text
    r = cli("info", str(out))
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("moment", MOMENTS)
def test_replay_signal_at_any_moment_exits_cleanly(ros_env, tmp_path, moment, sig):
    bag = good_bag(tmp_path / "g", n=400)
    play = Proc([str(BIN / "replay"), str(bag), "--loop", "--clock", "100"],
                ros_env, tmp_path, "replay")
    try:
        if moment == "start-up":
            signals_held(play.p.pid)
        elif moment == "shortly after":  # a second past the held signals (the interpreter's own
            signals_held(play.p.pid)        # start-up, before them, takes a second under load)
            time.sleep(1.0)
        else:
            play.wait_text("playing", timeout=60)
            time.sleep(1.0)
        text = _clean_exit(play, sig)
    finally:
        play.kill()
    if moment == "while busy":
        assert "Replayed" in text, text
