"""Progress output: plain rate / ETA lines in a log file, a bar only on a terminal."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import time

from quadgen.utils.progress import Progress, ProgressLine, StageProgress, format_seconds


def test_plain_lines_in_a_log_have_rate_and_eta():
    log = io.StringIO()
    with Progress(total=40, desc="cmoe", initial=10, interval_s=0.05, stream=log) as p:
        for _ in range(30):
            time.sleep(0.005)
            p.update(1)
            p.set_postfix(loss="0.5")
    text = log.getvalue()
    assert "\r" not in text  # no redrawn bar in a file
    lines = text.splitlines()
    assert len(lines) >= 2  # periodic lines plus the final one
    first = re.match(r"cmoe: (\d+)/40 steps \((\d+)%\), ([\d.e+-]+) steps/s, elapsed \d+ s, ETA (\d+) s", lines[0])
    assert first, lines[0]
    assert 10 < int(first.group(1)) < 40
    # the rate counts only this run's steps (a resumed run starts at 10), so the ETA follows it
    rate = float(first.group(3))
    assert abs(int(first.group(4)) - (40 - int(first.group(1))) / rate) <= 1
    assert lines[-1].startswith("cmoe: 40/40 steps (100%)") and "ETA" not in lines[-1] and "loss 0.5" in lines[-1]


def test_a_terminal_gets_a_bar_and_disabled_prints_nothing():
    tty = io.StringIO()
    with Progress(total=5, desc="pae", stream=tty, tty=True) as p:
        p.update(5)
    assert "\r" in tty.getvalue() and "pae" in tty.getvalue()
    quiet = io.StringIO()
    with Progress(total=5, desc="pae", stream=quiet, enabled=False, interval_s=0) as p:
        p.update(5)
    assert quiet.getvalue() == ""


def test_a_training_logged_to_a_file_writes_lines_not_a_bar(tmp_path):
    """The real trainer with its output redirected to a file, as a flow's log."""
    code = (
        "import torch\n"
        "from quadgen.training.trainer import Trainer, TrainerConfig\n"
        "m = torch.nn.Linear(2, 1)\n"
        "cfg = TrainerConfig(steps=30, batch_size=4, lr=1e-2, log_every=10, checkpoint_every=30)\n"
        "t = Trainer('tiny', m, cfg, '" + str(tmp_path / "net") + "', lambda g, s: torch.randn(4, 2, generator=g),\n"
        "            lambda b: ((m(b) ** 2).mean(), {}))\n"
        "t.fit()\n"
    )
    log = tmp_path / "train.log"
    with open(log, "w") as out:
        proc = subprocess.run([sys.executable, "-c", code], stdout=out, stderr=subprocess.STDOUT, timeout=120)
    text = log.read_text()
    assert proc.returncode == 0, text
    assert "\r" not in text
    assert re.search(r"^tiny: 30/30 steps \(100%\), [\d.e+-]+ steps/s", text, re.M), text


def test_flow_progress_eta_from_the_last_finished_run():
    out = io.StringIO()
    progress = StageProgress("paper", ["data_prep", "table1", "amp"], {"data_prep": 10.0, "table1": 100.0, "amp": 50.0},
                             stream=out)
    time.sleep(0.05)
    line = progress.done("data_prep")
    took = progress.seconds["data_prep"]
    # this run's first stage took `took` against 10 s before: the remaining 150 s scale the same way
    eta = re.search(r"ETA (.+) \(from the last finished run\)", line).group(1)
    assert eta == format_seconds(took / 10.0 * 150.0)
    assert line.startswith("[paper] 1/3 stages done (data_prep), elapsed")
    assert progress.done("table1").count("ETA") == 1
    assert progress.done("amp").endswith(", finished")
    first_run = StageProgress("paper", ["data_prep", "table1"], {}, stream=io.StringIO())
    assert "ETA unknown" in first_run.done("data_prep")


def test_format_seconds():
    assert [format_seconds(s) for s in (4.2, 185, 7620)] == ["4 s", "3 min 05 s", "2 h 07 min"]


def test_progress_line_logs_rate_and_eta_and_stays_quiet_on_short_runs():
    lines = []
    every = ProgressLine("generate 4 frames", every_s=0.0, say=lines.append)
    for done in range(1, 5):
        every(done, 4)
    assert len(lines) == 4 and lines[0].startswith("generate 4 frames: 1/4 frames (25 %), ")
    assert "ETA" in lines[0] and lines[-1].endswith(", done")
    quiet = []
    short = ProgressLine("generate 4 frames", every_s=60.0, say=quiet.append)
    for done in range(1, 5):
        short(done, 4)
    assert quiet == []  # finished before the first line was due
