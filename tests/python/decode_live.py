#!/usr/bin/env python3
"""Listens to a live teleswarm run over Zenoh and decodes it with nothing but docs/wire.md.

    python3 decode_live.py --listen tcp/127.0.0.1:7450 [--run-prefix 'teleswarm/*'] [--seconds 120]

Opens a peer-mode session listening on the endpoint (multicast scouting off), subscribes to the
observation samples (`obs/*`), the sent envelopes (`tx/*/*` in wall time; in virtual time the
observers' copies of every Done and Grant, `view/done/*` and `view/grant/*`, which carry them) and
the end of the run (`clock/end`), prints `ready` once subscribed, then decodes every sample with
`struct` alone. `--stall-ms` sleeps that long inside every sample's callback, to play an observer
too slow for the run (the run must not wait for it).
The run is over on `clock/end` (plus a short grace for samples still on their way), or when no
sample came for --idle seconds after at least one, or after --seconds in all. Then one JSON line:
the counts per key kind, each peer's last observation, a few envelopes per source, and the errors.
Exit status: 0 when every sample decoded, 1 on any decode error, 2 when nothing was heard.

Deliberately imports nothing of teleswarm: it is a check that the page is enough.
"""

import argparse
import json
import math
import queue
import struct
import sys
import time

import zenoh

VERSION = 1
VEC3 = struct.Struct("<3d")
HEADER = struct.Struct("<BQBHQQB")  # version, run_id, src_tag, src_id, seq, sent_at_ns, body_tag
SOURCES = {0: "operator", 1: "uav", 2: "netem"}
BODIES = {
    0: "UavState",
    1: "MasterCommand",
    2: "LeaderFeedback",
    3: "TopologyReport",
    4: "TopologyPrepare",
    5: "TopologyVote",
    6: "TopologyCommit",
}


class DecodeError(ValueError):
    pass


def vec3(b, off, name):
    v = VEC3.unpack_from(b, off)
    if not all(math.isfinite(x) for x in v):
        raise DecodeError(f"non-finite {name}: {v}")
    return list(v)


def peer_name(tag, pid):
    if tag not in SOURCES:
        raise DecodeError(f"unknown source tag {tag}")
    if tag == 1:
        if pid == 0:
            raise DecodeError("uav source with id 0")
        return f"uav{pid}"
    if pid != 0:
        raise DecodeError(f"{SOURCES[tag]} source with id {pid}")
    return SOURCES[tag]


def decode_envelope(b):
    """docs/wire.md, "Envelope": a 29-byte header, then the body its tag names."""
    if len(b) < 1 or b[0] != VERSION:
        raise DecodeError(f"not a version-{VERSION} envelope: first byte {b[:1].hex() or 'missing'}")
    if len(b) < HEADER.size:
        raise DecodeError(f"envelope of {len(b)} bytes, shorter than the header")
    _version, run_id, src_tag, src_id, seq, sent_at_ns, body_tag = HEADER.unpack_from(b, 0)
    off = HEADER.size
    env = dict(run_id=run_id, src=peer_name(src_tag, src_id), seq=seq, sent_at_ns=sent_at_ns)
    if body_tag == 0:
        size = 74
        if len(b) != off + size:
            raise DecodeError(f"UavState envelope of {len(b)} bytes, expected {off + size}")
        (env["id"],) = struct.unpack_from("<H", b, off)
        env["position_m"] = vec3(b, off + 2, "position_m")
        env["velocity_m_s"] = vec3(b, off + 26, "velocity_m_s")
        env["reference_velocity_m_s"] = vec3(b, off + 50, "reference_velocity_m_s")
    elif body_tag in (1, 2):
        size = 24
        if len(b) != off + size:
            raise DecodeError(f"{BODIES[body_tag]} envelope of {len(b)} bytes, expected {off + size}")
        name = "stylus_position_m" if body_tag == 1 else "velocity_m_s"
        env[name] = vec3(b, off, name)
    elif body_tag == 3:
        env["id"], env["epoch"] = struct.unpack_from("<HQ", b, off)
        env["position_m"] = vec3(b, off + 10, "position_m")
        (n,) = struct.unpack_from("<H", b, off + 34)
        env["silent"] = list(struct.unpack_from(f"<{n}H", b, off + 36))
        size = 36 + 2 * n
    elif body_tag in (4, 6):
        env["epoch"], env["switch_at_ns"], n = struct.unpack_from("<QQH", b, off)
        flat = struct.unpack_from(f"<{2 * n}H", b, off + 18)
        env["arcs"] = [{"listener": flat[2 * k], "source": flat[2 * k + 1]} for k in range(n)]
        size = 18 + 4 * n
    elif body_tag == 5:
        env["epoch"], env["id"], accept = struct.unpack_from("<QHB", b, off)
        if accept not in (0, 1):
            raise DecodeError(f"TopologyVote.accept byte {accept}")
        env["accept"] = accept == 1
        size = 11
    else:
        raise DecodeError(f"unknown body tag {body_tag}")
    if len(b) != off + size:
        raise DecodeError(f"{BODIES[body_tag]} envelope of {len(b)} bytes, expected {off + size}")
    env["body"] = BODIES[body_tag]
    return env


GRANT_HEAD = struct.Struct("<BBQQI")  # version, kind 0x13, from_ns, to_ns, count
DONE_HEAD = struct.Struct("<BBQQII")  # version, kind 0x14, t_ns, next_send_ns, queried, count


def carried(b, off, what):
    """An envelope inside a clock message: len u32 LE, then the envelope. Returns (envelope, end)."""
    (n,) = struct.unpack_from("<I", b, off)
    end = off + 4 + n
    if end > len(b):
        raise DecodeError(f"{what}: an envelope of {n} bytes runs past the message")
    return decode_envelope(b[off + 4 : end]), end


def decode_grant(b):
    """docs/wire.md, "Clock messages": a Grant and its deliveries (carried or named)."""
    version, kind, from_ns, to_ns, count = GRANT_HEAD.unpack_from(b, 0)
    if version != VERSION or kind != 0x13:
        raise DecodeError(f"not a Grant: version {version}, kind {kind:#x}")
    off, out = GRANT_HEAD.size, []
    for _ in range(count):
        at_ns, how = struct.unpack_from("<QB", b, off)
        off += 9
        if how == 0:
            env, off = carried(b, off, "grant")
            out.append(dict(at_ns=at_ns, envelope=env))
        elif how == 1:
            tag, pid, seq = struct.unpack_from("<BHQ", b, off)
            off += 11
            out.append(dict(at_ns=at_ns, src=peer_name(tag, pid), seq=seq))
        else:
            raise DecodeError(f"grant delivery `how` byte {how}")
        if not from_ns <= at_ns <= to_ns:
            raise DecodeError(f"a delivery at {at_ns} outside the window {from_ns}..={to_ns}")
    if off != len(b):
        raise DecodeError(f"Grant of {len(b)} bytes, its fields end at {off}")
    return dict(from_ns=from_ns, to_ns=to_ns, deliveries=out)


def decode_done(b):
    """docs/wire.md, "Clock messages": a Done and the envelopes it carries, with their destinations."""
    version, kind, t_ns, next_send_ns, queried, count = DONE_HEAD.unpack_from(b, 0)
    if version != VERSION or kind != 0x14:
        raise DecodeError(f"not a Done: version {version}, kind {kind:#x}")
    off, sent = DONE_HEAD.size, []
    for _ in range(count):
        tag, pid = struct.unpack_from("<BH", b, off)
        env, off = carried(b, off + 3, "done")
        env["dst"] = peer_name(tag, pid)
        sent.append(env)
    if off != len(b):
        raise DecodeError(f"Done of {len(b)} bytes, its fields end at {off}")
    return dict(t_ns=t_ns, next_send_ns=next_send_ns, queried=queried, sent=sent)


ENERGY = struct.Struct("<QQdQQdQQH")  # tx msgs, bits, J; rx msgs, bits, J; transmissions, unknown, links
ENERGY_LINK = struct.Struct("<BHBQQd")  # peer tag, peer id, direction, messages, bits, joules


def decode_energy(obs, off):
    """docs/wire.md, the energy block at `off`: totals, then link_count links. Returns (dict, end)."""
    tx_m, tx_b, tx_j, rx_m, rx_b, rx_j, transmissions, unknown, count = ENERGY.unpack_from(obs, off)
    for name, j in (("tx_joules", tx_j), ("rx_joules", rx_j)):
        if not math.isfinite(j):
            raise DecodeError(f"non-finite energy {name}: {j}")
    energy = dict(tx_messages=tx_m, tx_bits=tx_b, tx_joules=tx_j, rx_messages=rx_m, rx_bits=rx_b, rx_joules=rx_j,
                  transmissions=transmissions, unknown_distance=unknown, links={})
    off += ENERGY.size
    last = None
    for _ in range(count):
        tag, pid, direction, messages, bits, joules = ENERGY_LINK.unpack_from(obs, off)
        off += ENERGY_LINK.size
        if direction not in (0, 1):
            raise DecodeError(f"energy link direction byte {direction}")
        if last is not None and (tag, pid, direction) <= last:
            raise DecodeError("energy links out of order")
        last = (tag, pid, direction)
        key = f"{'tx' if direction == 0 else 'rx'}:{peer_name(tag, pid)}"
        energy["links"][key] = dict(messages=messages, bits=bits, joules=joules)
    return energy, off


def decode_obs_sample(b):
    """docs/wire.md, "Observation sample": the observation, then t_ns u64 LE as the last 8 bytes."""
    if len(b) < 1 or b[0] != VERSION:
        raise DecodeError(f"not a version-{VERSION} observation sample: first byte {b[:1].hex() or 'missing'}")
    if len(b) < 2 + 8:
        raise DecodeError(f"observation sample of {len(b)} bytes")
    (t_ns,) = struct.unpack_from("<Q", b, len(b) - 8)
    obs, kind = b[:-8], b[1]
    out = dict(t_ns=t_ns)
    if kind == 1:
        if len(obs) < 53:
            raise DecodeError(f"uav observation of {len(obs)} bytes, at least 53 + 66 expected")
        (out["id"],) = struct.unpack_from("<H", obs, 2)
        out["position_m"] = vec3(obs, 4, "position_m")
        out["velocity_m_s"] = vec3(obs, 28, "velocity_m_s")
        has_commanded = obs[52]
        if has_commanded not in (0, 1):
            raise DecodeError(f"has_commanded byte {has_commanded}")
        off = 77 if has_commanded else 53
        if has_commanded:
            out["commanded_velocity_m_s"] = vec3(obs, 53, "commanded_velocity_m_s")
        out["peer"] = peer_name(1, out["id"])
    elif kind == 0:
        out["stylus_position_m"] = vec3(obs, 2, "stylus_position_m")
        out["feedback_force_n"] = vec3(obs, 26, "feedback_force_n")
        out["hand_force_n"] = vec3(obs, 50, "hand_force_n")
        out["peer"] = "operator"
        off = 74
    else:
        raise DecodeError(f"unknown observation kind {kind}")
    out["energy"], size = decode_energy(obs, off)
    if len(obs) != size:
        raise DecodeError(f"{out['peer']} observation of {len(obs)} bytes, expected {size}")
    return out


def split_key(key, prefix_chunks):
    """`teleswarm/<run>/<kind>/...` -> (run, kind, rest)."""
    chunks = key.split("/")
    run = chunks[prefix_chunks - 1] if prefix_chunks >= 1 else ""
    return run, chunks[prefix_chunks], chunks[prefix_chunks + 1 :]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", required=True, help="endpoint to listen on, e.g. tcp/127.0.0.1:7450")
    ap.add_argument("--run-prefix", default="teleswarm/*", help="key prefix of the run (default teleswarm/*)")
    ap.add_argument("--seconds", type=float, default=120.0, help="give up after this long in all")
    ap.add_argument("--idle", type=float, default=3.0, help="the run is over after this long without a sample")
    ap.add_argument("--grace", type=float, default=0.5, help="keep listening this long after clock/end")
    ap.add_argument("--keep", type=int, default=3, help="envelopes to report per source")
    ap.add_argument("--align-ns", type=int, default=20_000_000, help="also report the last obs at a multiple of this")
    ap.add_argument("--stall-ms", type=float, default=0.0, help="sleep this long in every sample's callback")
    args = ap.parse_args()
    prefix = args.run_prefix.rstrip("/")
    prefix_chunks = len(prefix.split("/"))

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([args.listen]))
    config.insert_json5("connect/endpoints", "[]")
    config.insert_json5("scouting/multicast/enabled", "false")

    inbox = queue.Queue()

    def on_sample(sample):
        # On a zenoh thread: copy out and hand over; decoding happens on the main thread.
        inbox.put((str(sample.key_expr), sample.payload.to_bytes()))
        if args.stall_ms > 0:
            time.sleep(args.stall_ms / 1000.0)

    counts = {"obs": 0, "tx": 0, "grant": 0, "done": 0, "end": 0, "other": 0}
    last_obs = {}  # peer -> the last decoded observation (largest t_ns)
    last_aligned = {}  # peer -> the last decoded observation at a multiple of --align-ns
    obs_per_peer = {}
    envelopes = {}  # src -> the first few decoded envelopes
    tx_per_src = {}
    delivered_per_dst = {}  # carried in the Grants (virtual time)
    runs, run_ids = set(), set()
    errors = []

    def error(key, msg):
        if len(errors) < 20:
            errors.append(f"{key}: {msg}")
        else:
            errors[-1] = f"... and more ({key}: {msg})"

    def sent(src_key, e):
        if e["src"] != src_key:
            raise DecodeError(f"an envelope from {e['src']} on the key of {src_key}")
        run_ids.add(e["run_id"])
        s = e["src"]
        tx_per_src[s] = tx_per_src.get(s, 0) + 1
        kept = envelopes.setdefault(s, [])
        if len(kept) < args.keep:
            kept.append(e)

    def handle(key, payload):
        try:
            run, kind, rest = split_key(key, prefix_chunks)
        except IndexError:
            counts["other"] += 1
            error(key, "unexpected key")
            return
        runs.add(run)
        if kind == "obs" and len(rest) == 1:
            counts["obs"] += 1
            o = decode_obs_sample(payload)
            if o["peer"] != rest[0]:
                raise DecodeError(f"the observation of {o['peer']} on the key of {rest[0]}")
            p = o["peer"]
            obs_per_peer[p] = obs_per_peer.get(p, 0) + 1
            if p not in last_obs or o["t_ns"] >= last_obs[p]["t_ns"]:
                last_obs[p] = o
            if o["t_ns"] % args.align_ns == 0 and (p not in last_aligned or o["t_ns"] >= last_aligned[p]["t_ns"]):
                last_aligned[p] = o
        elif kind == "tx" and len(rest) == 2:
            counts["tx"] += 1
            e = decode_envelope(payload)
            e["dst"] = rest[1]
            sent(rest[0], e)
        elif kind == "view" and len(rest) == 2 and rest[0] == "done":
            counts["done"] += 1
            for e in decode_done(payload)["sent"]:
                sent(rest[1], e)
        elif kind == "view" and len(rest) == 2 and rest[0] == "grant":
            counts["grant"] += 1
            for d in decode_grant(payload)["deliveries"]:
                if "envelope" in d:
                    run_ids.add(d["envelope"]["run_id"])
                    delivered_per_dst[rest[1]] = delivered_per_dst.get(rest[1], 0) + 1
        elif kind == "clock" and rest == ["end"]:
            counts["end"] += 1
            if len(payload) != 0:
                raise DecodeError(f"clock/end with {len(payload)} bytes, expected none")
        else:
            counts["other"] += 1
            raise DecodeError("a key this script did not subscribe to")

    started = time.monotonic()
    with zenoh.open(config) as session:
        subs = [
            session.declare_subscriber(f"{prefix}/obs/*", on_sample),
            session.declare_subscriber(f"{prefix}/tx/*/*", on_sample),
            session.declare_subscriber(f"{prefix}/view/*/*", on_sample),
            session.declare_subscriber(f"{prefix}/clock/end", on_sample),
        ]
        print("ready", flush=True)
        heard_any = False
        last_heard = time.monotonic()
        end_at = None  # wall instant to stop at, once clock/end came
        why = "timeout"
        while True:
            now = time.monotonic()
            if now - started > args.seconds:
                why = "timeout"
                break
            if end_at is not None and now >= end_at:
                why = "clock/end"
                break
            if heard_any and end_at is None and now - last_heard > args.idle:
                why = "idle"
                break
            try:
                key, payload = inbox.get(timeout=0.05)
            except queue.Empty:
                continue
            heard_any = True
            last_heard = time.monotonic()
            try:
                handle(key, payload)
            except (DecodeError, struct.error, IndexError) as e:
                error(key, f"{type(e).__name__}: {e} (payload {payload[:32].hex()}{'...' if len(payload) > 32 else ''})")
            if key.endswith("/clock/end") and end_at is None:
                end_at = time.monotonic() + args.grace
        for s in subs:
            s.undeclare()
    # Whatever was queued when we stopped listening.
    while True:
        try:
            key, payload = inbox.get_nowait()
        except queue.Empty:
            break
        try:
            handle(key, payload)
        except (DecodeError, struct.error, IndexError) as e:
            error(key, f"{type(e).__name__}: {e}")

    def pos(o):
        return {"t_ns": o["t_ns"], "position_m": o.get("position_m", o.get("stylus_position_m")), "energy": o["energy"]}

    report = {
        "ended_by": why,
        "runs": sorted(runs),
        "run_ids": sorted(run_ids),
        "counts": counts,
        "obs_per_peer": obs_per_peer,
        "tx_per_src": tx_per_src,
        "delivered_per_dst": delivered_per_dst,
        "last_obs": {p: pos(o) for p, o in sorted(last_obs.items())},
        "last_obs_aligned": {p: pos(o) for p, o in sorted(last_aligned.items())},
        "envelopes": {
            s: [
                {
                    "src": e["src"],
                    "dst": e["dst"],
                    "seq": e["seq"],
                    "sent_at_ns": e["sent_at_ns"],
                    "body": e["body"],
                    "position_m": e.get("position_m"),
                }
                for e in kept
            ]
            for s, kept in sorted(envelopes.items())
        },
        "errors": errors,
    }
    print(json.dumps(report), flush=True)
    if errors:
        return 1
    if counts["obs"] + counts["tx"] + counts["done"] == 0:
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
