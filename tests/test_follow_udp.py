"""htc-plan follow --udp on localhost: a scripted sender of 100 commands at about 50 Hz with
malformed and out-of-range datagrams among them, bounded in count and time; every valid command
is answered with a setpoint, the bad ones are counted and ignored, and silence stops the machine."""

import json
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from oracle import judge_plan

from htc_plan.follow.udp import COMMAND, SETPOINT, pack_command, parse, unpack_setpoint
from htc_plan.model.plan import read_plan_csv


def test_the_datagram_formats_are_the_documented_sizes_and_bad_ones_are_named():
    assert COMMAND.size == 44 and SETPOINT.size == 116
    assert parse(pack_command(7, 1.5, (0.1, -0.2, 3.0))).g == (0.1, -0.2, 3.0)
    assert parse(pack_command(7, 1.5, (0.0, 0.0, 1.0), stop=True)).stop
    assert parse(b"HTCC" + bytes(40)) == "malformed"  # version 0
    assert parse(pack_command(1, 0.0, (0.0, 0.0, 1.0))[:-1]) == "malformed"
    assert parse(b"XXXX" + pack_command(1, 0.0, (0.0, 0.0, 1.0))[4:]) == "malformed"
    assert parse(pack_command(1, 0.0, (float("inf"), 0.0, 1.0))) == "out of range"
    assert parse(pack_command(1, 0.0, (0.0, 0.0, 25.0))) == "out of range"


@pytest.mark.slow
def test_a_simulator_over_udp_is_answered_and_its_silence_stops_the_machine(tmp_path):
    out = tmp_path / "udp"
    proc = subprocess.Popen([sys.executable, "-m", "htc_plan.cli", "follow", "--udp", "127.0.0.1:0", "--out",
                             str(out), "--watchdog", "0.3", "--quiet"], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        port = int(re.search(r"listening on 127\.0\.0\.1:(\d+) \(UDP\)", line).group(1))
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sender.settimeout(1.0)
        replies, bad = [], 0
        for i in range(100):
            sender.sendto(pack_command(i, i * 0.02, (0.0, 0.0, 1.0 + 2.0 * min(i / 50, 1.0))), ("127.0.0.1", port))
            if i % 10 == 5:
                sender.sendto(b"not a command", ("127.0.0.1", port))
                bad += 1
            if i % 10 == 7:
                sender.sendto(pack_command(i, i * 0.02, (float("nan"), 0.0, 1.0)), ("127.0.0.1", port))
                bad += 1
            try:
                replies.append(unpack_setpoint(sender.recvfrom(256)[0]))
            except TimeoutError:
                pass
            time.sleep(0.02)
        code = proc.wait(timeout=60)  # silence from here: the watchdog's stop, then rest
    finally:
        proc.kill()
    assert code == 0, proc.stderr.read()
    assert len(replies) >= 90 and {r[0] for r in replies} <= {0, 1}  # tracking or fall-back while commanded
    seqs = [r[1] for r in replies]
    assert seqs == sorted(seqs) and seqs[-1] == 99
    summary = json.loads((out / "summary.json").read_text())
    udp = summary["follow"]["udp"]
    assert udp["malformed"] == bad // 2 and udp["out of range"] == bad // 2
    assert udp["taken"] + udp["superseded"] == 100 and udp["answered"] == udp["taken"]
    assert summary["follow"]["stops"][0]["why"] == "no command for 0.3 s"
    plan = read_plan_csv(out / "plan.csv")
    assert judge_plan(plan) == []
    assert np.all(np.abs(plan.joints[-1, 1:]) <= 1e-3)  # at rest at the end
    assert replies[-1][4][2] > 2.5  # the last answer's Gz: it followed the ramp to 3 g


def test_follow_needs_a_file_or_a_udp_address_and_a_good_one(tmp_path):
    for args, words in ((["--out", str(tmp_path / "a")], "one of the two"),
                        (["--udp", "localhost", "--out", str(tmp_path / "b")], "HOST:PORT"),
                        (["--udp", "127.0.0.1:99999", "--out", str(tmp_path / "c")], "port from 0 to 65535")):
        run = subprocess.run([sys.executable, "-m", "htc_plan.cli", "follow", *args], capture_output=True, text=True)
        assert run.returncode == 2 and run.stderr.count("\n") == 1 and words in run.stderr, run.stderr
        assert not any(tmp_path.iterdir())
