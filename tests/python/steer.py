#!/usr/bin/env python3
"""Steer a live teleswarm run's operator from Python (docs/wire.md, "Live operator input").

Listens on --listen (the run connects to it with `teleswarm run --observer EP`), waits for the
run's clock/start, then publishes the stylus target of each --phase on
teleswarm/<run>/input/operator at --rate-hz, from the start instant on the sender's clock, and
stops publishing after the last phase. It also sends one sample of each bad kind (wrong version,
short, out of range, non-finite) during the first phase, and listens to
teleswarm/<run>/feedback/operator. When the run's clock/end comes (or --seconds pass), it prints
one JSON line: what it sent and the feedback it heard.

A phase is FROM_S:TO_S:X,Y,Z (seconds since the run's start; metres, stylus frame).
"""

import argparse
import json
import struct
import sys
import threading
import time

import zenoh

VERSION = 1
LAYOUT = struct.Struct("<BQQddd")  # version, seq, sender's time (ns since the UNIX epoch), x, y, z
assert LAYOUT.size == 41


def encode(seq, xyz, version=VERSION):
    return LAYOUT.pack(version, seq, time.time_ns(), *xyz)


def decode(payload):
    version, seq, sent_ns, x, y, z = LAYOUT.unpack(payload)
    if version != VERSION:
        raise ValueError(f"version {version}")
    return seq, sent_ns, (x, y, z)


def parse_phase(text):
    start, end, xyz = text.split(":")
    return float(start), float(end), tuple(float(v) for v in xyz.split(","))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", required=True)
    ap.add_argument("--phase", action="append", type=parse_phase, required=True)
    ap.add_argument("--rate-hz", type=float, default=50.0)
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--bad-outside", type=float, nargs=3, default=[0.5, 0.0, 0.0], help="an out-of-range target")
    args = ap.parse_args()

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([args.listen]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)

    started = threading.Event()
    ended = threading.Event()
    found = {}
    feedback = []

    def on_start(sample):
        run = str(sample.key_expr).split("/")[1]
        (start_ns,) = struct.unpack("<Q", bytes(sample.payload.to_bytes())[-8:])
        found.setdefault("run", run)
        found.setdefault("start_ns", start_ns)
        started.set()

    def on_feedback(sample):
        try:
            feedback.append(decode(bytes(sample.payload.to_bytes())))
        except (ValueError, struct.error) as e:
            found.setdefault("feedback_errors", []).append(str(e))

    subs = [
        session.declare_subscriber("teleswarm/*/clock/start", on_start),
        session.declare_subscriber("teleswarm/*/clock/end", lambda s: ended.set()),
        session.declare_subscriber("teleswarm/*/feedback/operator", on_feedback),
    ]
    print("ready", flush=True)
    deadline = time.monotonic() + args.seconds
    if not started.wait(timeout=args.seconds):
        print(json.dumps({"error": "no clock/start heard"}), flush=True)
        sys.exit(1)
    key = f"teleswarm/{found['run']}/input/operator"
    publisher = session.declare_publisher(key)
    sent, bad_sent, seq = 0, {}, 0
    period = 1.0 / args.rate_hz
    last_end = max(p[1] for p in args.phase)
    while not ended.is_set() and time.monotonic() < deadline:
        # On the sender's clock, from the run's start instant (both on this host).
        t = (time.time_ns() - found["start_ns"]) / 1e9
        if t >= last_end:
            break
        target = next((p[2] for p in args.phase if p[0] <= t < p[1]), None)
        if target is not None:
            seq += 1
            publisher.put(encode(seq, target))
            sent += 1
            first = args.phase[0]
            if first[0] + 0.5 <= t and not bad_sent:
                bad_sent = {"version": 1, "length": 1, "out_of_range": 1, "non_finite": 1}
                publisher.put(encode(seq + 1, target, version=VERSION + 1))
                publisher.put(encode(seq + 1, target)[:40])
                publisher.put(encode(seq + 1, args.bad_outside))
                publisher.put(encode(seq + 1, (0.0, float("nan"), 0.0)))
        next_at = found["start_ns"] / 1e9 + max(t, 0.0) // period * period + period
        time.sleep(max(0.0, next_at - time.time_ns() / 1e9))
    stopped_at_s = (time.time_ns() - found["start_ns"]) / 1e9
    ended.wait(timeout=max(0.0, deadline - time.monotonic()))
    time.sleep(1.0)  # the operator's last feedback may come after netem's clock/end
    for s in subs:
        s.undeclare()
    report = {
        "run": found["run"],
        "sent": sent,
        "bad_sent": bad_sent,
        "stopped_at_s": stopped_at_s,
        "feedback": len(feedback),
        "feedback_seq_increasing": all(a[0] < b[0] for a, b in zip(feedback, feedback[1:])),
        "feedback_last": feedback[-1][2] if feedback else None,
        "feedback_max_n": max((max(abs(v) for v in f[2]) for f in feedback), default=0.0),
        "feedback_errors": found.get("feedback_errors", []),
        "ended": ended.is_set(),
    }
    print(json.dumps(report), flush=True)
    session.close()


if __name__ == "__main__":
    main()
