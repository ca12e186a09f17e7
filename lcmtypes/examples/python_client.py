#!/usr/bin/env python3
"""Script the hsc rig from Python with the official LCM module.

Publishes the human's intent (a pre-designed path with its preview over the controller
horizon), sends trial commands and waits for the daemon's answer on HSC_EVENT, and prints the
wheel state hscd publishes on HSC_WHEEL_STATE.

Generate the message types first (official lcm-gen, any 1.5.x):

    lcm-gen -p --ppath /tmp/hsc-py lcmtypes/hsc/*.lcm

then run

    python3 lcmtypes/examples/python_client.py --types /tmp/hsc-py            # drive a trial
    python3 lcmtypes/examples/python_client.py --types /tmp/hsc-py --self-test

--self-test needs no daemon: it publishes one human intent and one trial command and reads both
back itself over the bus, checking every field (exit status 0 on success).
"""

import argparse
import math
import os
import sys
import time
import uuid

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"

# Paper values (spec/algorithm.md section 5): Ts = 0.1 s, Np = 20, so Np + 1 preview samples.
TS_S = 0.1
PREVIEW_SAMPLES = 21


def import_types(types_dir):
    """Imports the generated `hsc` package (from --types, else from PYTHONPATH)."""
    if types_dir:
        sys.path.insert(0, types_dir)
    try:
        import hsc  # noqa: F401  (the package lcm-gen -p writes)
        from hsc import event_t, human_intent_t, trial_cmd_t, wheel_state_t
    except ImportError as e:
        sys.exit(
            f"cannot import the hsc message types ({e}).\n"
            "Generate them with:  lcm-gen -p --ppath DIR lcmtypes/hsc/*.lcm\n"
            "and pass --types DIR (or put DIR on PYTHONPATH)."
        )
    return event_t, human_intent_t, trial_cmd_t, wheel_state_t


def now_utime():
    """Microseconds since the Unix epoch, the unit of every utime field."""
    return int(time.time() * 1e6)


def human_path_rad(t_s):
    """The paper's human intent: 0.3 sin(2 pi t / 14)."""
    return 0.3 * math.sin(2.0 * math.pi * t_s / 14.0)


class Client:
    def __init__(self, lcm_module, url, types, source):
        self.lcm = lcm_module.LCM(url)
        self.event_t, self.human_intent_t, self.trial_cmd_t, self.wheel_state_t = types
        self.source = source
        # Sequence numbers must grow across runs too (the daemon rejects a seq it has already
        # seen from a sender), so they start at the current time in microseconds.
        self.seq = now_utime()

    def next_seq(self):
        self.seq += 1
        return self.seq

    def human_intent(self, t_start_s, t0_utime, k_h=1.0, b_h=0.01):
        """An intent whose preview starts at t_start_s (seconds into the trial)."""
        msg = self.human_intent_t()
        msg.utime = now_utime()
        msg.seq = self.next_seq()
        msg.preview_start_utime = t0_utime + int(round(t_start_s * 1e6))
        msg.preview_start_sample = int(round(t_start_s / TS_S))
        msg.ts_s = TS_S
        msg.n = PREVIEW_SAMPLES
        msg.preview_angle_rad = [
            human_path_rad(t_start_s + i * TS_S) for i in range(PREVIEW_SAMPLES)
        ]
        msg.k_h_nm_per_rad = k_h
        msg.b_h_nms_per_rad = b_h
        msg.source = self.source
        return msg

    def trial_cmd(self, command, trial_id=0, adaptive=True, epsilon_nm=0.1):
        msg = self.trial_cmd_t()
        msg.utime = now_utime()
        msg.seq = self.next_seq()
        msg.command = command
        t = self.trial_cmd_t
        msg.condition = t.CONDITION_ADAPTIVE if adaptive else t.CONDITION_FIXED
        msg.epsilon_nm = epsilon_nm
        msg.solver = t.SOLVER_CLAMP
        msg.fixed_b_a_nms_per_rad = 0.01
        msg.fixed_k_a_nm_per_rad = 1.0
        msg.participant_id = "P00"
        msg.session_id = "python-example"
        msg.trial_id = trial_id
        msg.source = self.source
        return msg

    def command_and_wait(self, cmd, timeout_s=1.0):
        """Publishes a trial command and waits for the event that echoes its seq."""
        answer = {}

        def on_event(_channel, data):
            ev = self.event_t.decode(data)
            if ev.cmd_seq == cmd.seq:
                answer["event"] = ev

        sub = self.lcm.subscribe("HSC_EVENT", on_event)
        try:
            self.lcm.publish("HSC_TRIAL_CMD", cmd.encode())
            deadline = time.monotonic() + timeout_s
            while "event" not in answer and time.monotonic() < deadline:
                self.lcm.handle_timeout(50)
        finally:
            self.lcm.unsubscribe(sub)
        ev = answer.get("event")
        if ev is None:
            print(f"command {cmd.command} (seq {cmd.seq}): no answer from hscd")
            return False
        ok = ev.kind == self.event_t.KIND_COMMAND_ACCEPTED
        verdict = "accepted" if ok else f"rejected (reason {ev.reason})"
        print(f"command {cmd.command} (seq {cmd.seq}) {verdict}: {ev.text}")
        return ok


def run_trial(client, duration_s, trial_id):
    """Arms the rig, runs one adaptive trial following the paper's path, and prints the wheel."""
    t = client.trial_cmd_t
    if not client.command_and_wait(client.trial_cmd(t.CMD_ARM)):
        return 1
    if not client.command_and_wait(client.trial_cmd(t.CMD_START_TRIAL, trial_id=trial_id)):
        client.command_and_wait(client.trial_cmd(t.CMD_DISARM))
        return 1

    printed = {"count": 0}

    def on_wheel(_channel, data):
        ws = client.wheel_state_t.decode(data)
        printed["count"] += 1
        if printed["count"] % 100 == 0:  # about 10 lines a second at 1 kHz
            print(
                f"tick {ws.tick:8d}  angle {ws.angle_rad:+.4f} rad  rate {ws.rate_rad_s:+.3f} "
                f"rad/s  motor {ws.torque_applied_nm:+.3f} N*m  state {ws.state}"
            )

    sub = client.lcm.subscribe("HSC_WHEEL_STATE", on_wheel)
    t0_utime = now_utime()
    start = time.monotonic()
    next_intent = start
    try:
        while time.monotonic() - start < duration_s:
            if time.monotonic() >= next_intent:
                elapsed = time.monotonic() - start
                msg = client.human_intent(elapsed, t0_utime)
                client.lcm.publish("HSC_HUMAN_INTENT", msg.encode())
                next_intent += TS_S
            client.lcm.handle_timeout(10)
    finally:
        client.lcm.unsubscribe(sub)
        client.command_and_wait(client.trial_cmd(t.CMD_STOP_TRIAL))
        client.command_and_wait(client.trial_cmd(t.CMD_DISARM))
    print(f"{printed['count']} wheel states received")
    return 0


def self_test(client, timeout_s=5.0):
    """Publishes a human intent and a trial command, receives both, compares every field."""
    sent_intent = client.human_intent(1.0, now_utime(), k_h=0.75, b_h=0.02)
    sent_cmd = client.trial_cmd(client.trial_cmd_t.CMD_START_TRIAL, trial_id=7)
    got = {}

    def on_intent(_channel, data):
        msg = client.human_intent_t.decode(data)
        if msg.source == client.source:  # ignore anybody else on the bus
            got["intent"] = msg

    def on_cmd(_channel, data):
        msg = client.trial_cmd_t.decode(data)
        if msg.source == client.source:
            got["cmd"] = msg

    client.lcm.subscribe("HSC_HUMAN_INTENT", on_intent)
    client.lcm.subscribe("HSC_TRIAL_CMD", on_cmd)
    deadline = time.monotonic() + timeout_s
    next_send = 0.0
    # Re-publish every 200 ms: the first datagrams can go out before the receive side is up.
    while len(got) < 2 and time.monotonic() < deadline:
        if time.monotonic() >= next_send:
            client.lcm.publish("HSC_HUMAN_INTENT", sent_intent.encode())
            client.lcm.publish("HSC_TRIAL_CMD", sent_cmd.encode())
            next_send = time.monotonic() + 0.2
        client.lcm.handle_timeout(50)

    failures = []
    for key, sent in (("intent", sent_intent), ("cmd", sent_cmd)):
        msg = got.get(key)
        if msg is None:
            failures.append(f"{key}: nothing received within {timeout_s} s")
            continue
        for field in sent.__slots__:
            a, b = getattr(sent, field), getattr(msg, field)
            if isinstance(a, (list, tuple)):
                a, b = list(a), list(b)
            if a != b:
                failures.append(f"{key}.{field}: sent {a!r}, received {b!r}")
    if failures:
        print("self-test FAILED:\n  " + "\n  ".join(failures))
        return 1
    intent = got["intent"]
    print(
        f"self-test ok: human_intent_t seq {intent.seq} with {intent.n} preview samples "
        f"(K_H {intent.k_h_nm_per_rad}), trial_cmd_t seq {got['cmd'].seq} "
        f"command {got['cmd'].command}"
    )
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--types", help="directory lcm-gen -p wrote the hsc package into")
    ap.add_argument(
        "--url",
        default=os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL),
        help=f"LCM URL (default: $LCM_DEFAULT_URL or {DEFAULT_URL})",
    )
    ap.add_argument("--self-test", action="store_true", help="loop back over the bus, no daemon")
    ap.add_argument("--duration", type=float, default=30.0, help="trial length, s")
    ap.add_argument("--trial-id", type=int, default=1)
    args = ap.parse_args()

    types = import_types(args.types)
    try:
        import lcm
    except ImportError:
        sys.exit("the official `lcm` Python module is missing: pip install lcm==1.5.3")
    source = f"python_client {uuid.uuid4().hex[:12]}"
    client = Client(lcm, args.url, types, source)
    if args.self_test:
        return self_test(client)
    return run_trial(client, args.duration, args.trial_id)


if __name__ == "__main__":
    sys.exit(main())
