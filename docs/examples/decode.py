#!/usr/bin/env python3
"""Listens to a live teleswarm run over Zenoh and decodes every message with nothing but docs/wire.md.

    python3 docs/examples/decode.py --listen tcp/127.0.0.1:7450     # then: teleswarm run --observer tcp/127.0.0.1:7450
    python3 docs/examples/decode.py --connect tcp/127.0.0.1:PORT    # netem's endpoint, as `teleswarm run` prints it

This is the example of docs/wire.md ("Decoding in Python"): every code block of that section is
a verbatim excerpt of this file, and tests/python_decode.rs runs this file against a live default
run in CI, so that neither can rot. It imports nothing of teleswarm; `struct` decodes everything,
`eclipse-zenoh` (the 1.10 line: `python3 -m pip install 'eclipse-zenoh==1.10.*'`) only brings the bytes.

It subscribes to the observation samples (`obs/*`), the envelopes on `tx/*/*` and `rx/*` (wall
time), the observers' copies of every Grant and Done (`view/*/*`, virtual time: they carry the
envelopes), `clock/passed`, `clock/start` and `clock/end`, and prints `ready` once subscribed. Zenoh's callback
only queues the bytes; the main thread decodes each one as it comes and rejects what the page
says a reader rejects. It stops on `clock/end` (plus --grace for samples still on their way), after
--idle seconds without a sample once one came, or after --seconds in all, and prints one JSON line:
the counts per key family and body, what each peer sent and was handed, each peer's last
observation, summary.json's `leader_velocity_tracking_corr` recomputed from the leader's samples,
and the decode errors (at most 20); with `--fuzz N`, how N mutations of what it heard were
rejected (never with another exception than `DecodeError` or `struct.error`). `--example` decodes the page's example envelope instead. Exit status: 0 when every message decoded, 1 on
any decode error, 2 when nothing was heard. --stall-ms sleeps that long inside every sample's
callback, to play an observer too slow for the run (the run must not wait for it).
"""

import argparse
import json
import math
import queue
import struct
import sys
import time

# --- envelopes (docs/wire.md, "Envelope") ---------------------------------------------------------

VERSION = 2
VEC3 = struct.Struct("<3d")
HEADER = struct.Struct("<BQBHQQB")  # version, run_id, src_tag, src_id, seq, sent_at_ns, body_tag: 29 bytes
SOURCES = {0: "operator", 1: "uav", 2: "netem"}
BODIES = {
    0: "UavState",
    1: "MasterCommand",
    2: "LeaderFeedback",
    3: "TopologyReport",
    4: "TopologyPrepare",
    5: "TopologyVote",
    6: "TopologyCommit",
    7: "PeerLost",
    8: "HandoverOffer",
    9: "HandoverAccept",
    10: "EnvironmentReport",
}


class DecodeError(ValueError):
    """A message docs/wire.md says to reject: count it and drop it (so is a `struct.error`)."""


def vec3(b, off, name):
    v = VEC3.unpack_from(b, off)
    if not all(math.isfinite(x) for x in v):
        raise DecodeError(f"non-finite {name}: {v}")
    return list(v)


def peer_name(tag, pid):
    """A (tag, id) pair as keys write it: operator, netem, uav<N>."""
    if tag not in SOURCES:
        raise DecodeError(f"unknown peer tag {tag}")
    if tag == 1:
        if pid == 0:
            raise DecodeError("uav with id 0")
        return f"uav{pid}"
    if pid != 0:
        raise DecodeError(f"{SOURCES[tag]} with id {pid}")
    return SOURCES[tag]


def decode_body(b, off, tag):
    """The body of tag `tag` at `off`: (its fields, where it ends)."""
    if tag == 0:
        (uav_id,) = struct.unpack_from("<H", b, off)
        (yaw,) = struct.unpack_from("<d", b, off + 74)
        if not math.isfinite(yaw):
            raise DecodeError(f"non-finite yaw_rad: {yaw}")
        return dict(id=uav_id, position_m=vec3(b, off + 2, "position_m"), velocity_m_s=vec3(b, off + 26, "velocity_m_s"),
                    reference_velocity_m_s=vec3(b, off + 50, "reference_velocity_m_s"), yaw_rad=yaw), off + 82
    if tag == 1:
        return dict(stylus_position_m=vec3(b, off, "stylus_position_m")), off + 24
    if tag == 2:
        return dict(velocity_m_s=vec3(b, off, "velocity_m_s")), off + 24
    if tag == 3:
        uav_id, epoch = struct.unpack_from("<HQ", b, off)
        position = vec3(b, off + 10, "position_m")
        (n,) = struct.unpack_from("<H", b, off + 34)
        silent = list(struct.unpack_from(f"<{n}H", b, off + 36))
        return dict(id=uav_id, epoch=epoch, position_m=position, silent=silent), off + 36 + 2 * n
    if tag in (4, 6):
        epoch, switch_at_ns, n = struct.unpack_from("<QQH", b, off)
        flat = struct.unpack_from(f"<{2 * n}H", b, off + 18)
        arcs = [dict(listener=flat[2 * k], source=flat[2 * k + 1]) for k in range(n)]
        return dict(epoch=epoch, switch_at_ns=switch_at_ns, arcs=arcs), off + 18 + 4 * n
    if tag == 5:
        epoch, uav_id, accept = struct.unpack_from("<QHB", b, off)
        if accept not in (0, 1):
            raise DecodeError(f"TopologyVote.accept byte {accept}")
        return dict(epoch=epoch, id=uav_id, accept=accept == 1), off + 11
    if tag == 7:
        peer_tag, peer_id = struct.unpack_from("<BH", b, off)
        return dict(peer=peer_name(peer_tag, peer_id)), off + 3
    if tag in (8, 9):
        (leader,) = struct.unpack_from("<H", b, off)
        return dict(leader=leader), off + 2
    if tag == 10:
        return dict(force_n=vec3(b, off, "force_n")), off + 24
    raise DecodeError(f"unknown body tag {tag}")


def decode_envelope(b):
    """One envelope: the 29-byte header, then the body its tag names, and nothing after it."""
    if len(b) < 1 or b[0] != VERSION:
        raise DecodeError(f"not a version-{VERSION} envelope: first byte {b[:1].hex() or 'missing'}")
    _version, run_id, src_tag, src_id, seq, sent_at_ns, body_tag = HEADER.unpack_from(b, 0)
    env = dict(run_id=run_id, src=peer_name(src_tag, src_id), seq=seq, sent_at_ns=sent_at_ns,
               body=BODIES.get(body_tag, body_tag))
    fields, end = decode_body(b, HEADER.size, body_tag)
    if end != len(b):
        raise DecodeError(f"{env['body']} envelope of {len(b)} bytes, expected {end}")
    env.update(fields)
    return env


def example():
    """docs/wire.md's example envelope ("Example"): uav1's LeaderFeedback, its message 42, at 1.5 s."""
    print(decode_envelope(bytes.fromhex(
        "0208070605040302010101002a00000000000000002f685900000000"
        "02000000000000f03f00000000000004c0000000000000c03f"
    )))
    # {'run_id': 72623859790382856, 'src': 'uav1', 'seq': 42, 'sent_at_ns': 1500000000, 'body': 'LeaderFeedback', 'velocity_m_s': [1.0, -2.5, 0.125]}
    print(hex(run_id("teleswarm")))
    # 0x5bcdadc1df2e518e


# --- observation samples (docs/wire.md, "Observation sample") ------------------------------------

ENERGY = struct.Struct("<QQdQQdQQH")  # tx msgs, bits, J; rx msgs, bits, J; transmissions, unknown, link_count
ENERGY_LINK = struct.Struct("<BHBQQd")  # peer tag, peer id, direction, messages, bits, joules: 28 bytes


def decode_energy(obs, off):
    """The energy block at `off`: totals, then link_count links. Returns (the block, where it ends)."""
    tx_m, tx_b, tx_j, rx_m, rx_b, rx_j, transmissions, unknown, count = ENERGY.unpack_from(obs, off)
    if not (math.isfinite(tx_j) and math.isfinite(rx_j)):
        raise DecodeError(f"non-finite energy: {tx_j}, {rx_j}")
    energy = dict(tx_messages=tx_m, tx_bits=tx_b, tx_joules=tx_j, rx_messages=rx_m, rx_bits=rx_b, rx_joules=rx_j,
                  transmissions=transmissions, unknown_distance=unknown, links={})
    off += ENERGY.size  # 66
    last = None
    for _ in range(count):
        tag, pid, direction, messages, bits, joules = ENERGY_LINK.unpack_from(obs, off)
        off += ENERGY_LINK.size
        if direction not in (0, 1) or not math.isfinite(joules):
            raise DecodeError(f"energy link: direction byte {direction}, joules {joules}")
        if last is not None and (tag, pid, direction) <= last:
            raise DecodeError("energy links out of order")
        last = (tag, pid, direction)
        key = f"{'tx' if direction == 0 else 'rx'}:{peer_name(tag, pid)}"
        energy["links"][key] = dict(messages=messages, bits=bits, joules=joules)
    return energy, off


def decode_obs_sample(b):
    """An observation sample: the observation (version byte first), then t_ns u64 LE as the last 8 bytes."""
    if len(b) < 1 or b[0] != VERSION:
        raise DecodeError(f"not a version-{VERSION} observation sample: first byte {b[:1].hex() or 'missing'}")
    if len(b) < 2 + 8:
        raise DecodeError(f"observation sample of {len(b)} bytes")
    (t_ns,) = struct.unpack_from("<Q", b, len(b) - 8)
    obs, kind = b[:-8], b[1]
    out = dict(t_ns=t_ns)
    if kind == 1:
        (uav_id,) = struct.unpack_from("<H", obs, 2)
        out.update(peer=peer_name(1, uav_id), position_m=vec3(obs, 4, "position_m"),
                   velocity_m_s=vec3(obs, 28, "velocity_m_s"))
        (has_commanded,) = struct.unpack_from("<B", obs, 52)  # struct.error if short, like the rest
        if has_commanded == 1:
            out["commanded_velocity_m_s"] = vec3(obs, 53, "commanded_velocity_m_s")
        elif has_commanded != 0:
            raise DecodeError(f"has_commanded byte {has_commanded}")
        off = 77 if has_commanded else 53
    elif kind == 0:
        out.update(peer="operator", stylus_position_m=vec3(obs, 2, "stylus_position_m"),
                   feedback_force_n=vec3(obs, 26, "feedback_force_n"), hand_force_n=vec3(obs, 50, "hand_force_n"))
        off = 74
    else:
        raise DecodeError(f"unknown observation kind {kind}")
    out["energy"], end = decode_energy(obs, off)
    if end != len(obs):
        raise DecodeError(f"{out['peer']} observation of {len(obs)} bytes, expected {end}")
    return out


# --- clock messages (docs/wire.md, "Clock messages") ---------------------------------------------

GRANT_HEAD = struct.Struct("<BBQQI")  # version, kind 0x13, from_ns, to_ns, count: 22 bytes
DONE_HEAD = struct.Struct("<BBQQII")  # version, kind 0x14, t_ns, next_send_ns, queried, count: 26 bytes


def carried(b, off):
    """An envelope inside a clock message: len u32 LE, then the envelope. Returns (envelope, where it ends)."""
    (n,) = struct.unpack_from("<I", b, off)
    if off + 4 + n > len(b):
        raise DecodeError(f"a carried envelope of {n} bytes runs past the message")
    return decode_envelope(b[off + 4 : off + 4 + n]), off + 4 + n


def decode_grant(b):
    """A Grant (clock/tick/<peer>, copy on view/grant/<peer>): a window and its deliveries to <peer>."""
    version, kind, from_ns, to_ns, count = GRANT_HEAD.unpack_from(b, 0)
    if version != VERSION or kind != 0x13:
        raise DecodeError(f"not a Grant: version {version}, kind {kind:#x}")
    if to_ns < from_ns:
        raise DecodeError(f"a Grant from {from_ns} to {to_ns}")
    off, deliveries = GRANT_HEAD.size, []
    for _ in range(count):
        at_ns, how = struct.unpack_from("<QB", b, off)
        off += 9
        if how == 0:  # carried: the envelope is here
            env, off = carried(b, off)
            deliveries.append(dict(at_ns=at_ns, envelope=env))
        elif how == 1:  # queried: a forwarded request or a vote, which came as a Zenoh query or reply
            tag, pid, seq = struct.unpack_from("<BHQ", b, off)
            off += 11
            deliveries.append(dict(at_ns=at_ns, src=peer_name(tag, pid), seq=seq))
        else:
            raise DecodeError(f"Grant delivery `how` byte {how}")
        if not from_ns <= at_ns <= to_ns or (len(deliveries) > 1 and at_ns < deliveries[-2]["at_ns"]):
            raise DecodeError(f"a delivery at {at_ns} out of order or outside the window {from_ns}..={to_ns}")
    if off != len(b):
        raise DecodeError(f"Grant of {len(b)} bytes, its fields end at {off}")
    return dict(from_ns=from_ns, to_ns=to_ns, deliveries=deliveries)


def decode_done(b):
    """A Done (clock/done/<peer>, copy on view/done/<peer>): what <peer> sent in its window."""
    version, kind, t_ns, next_send_ns, queried, count = DONE_HEAD.unpack_from(b, 0)
    if version != VERSION or kind != 0x14:
        raise DecodeError(f"not a Done: version {version}, kind {kind:#x}")
    off, sent = DONE_HEAD.size, []
    for _ in range(count):
        tag, pid = struct.unpack_from("<BH", b, off)
        env, off = carried(b, off + 3)
        env["dst"] = peer_name(tag, pid)
        sent.append(env)
    if off != len(b):
        raise DecodeError(f"Done of {len(b)} bytes, its fields end at {off}")
    return dict(t_ns=t_ns, next_send_ns=next_send_ns, queried=queried, sent=sent)


def decode_start(b):
    """Start (clock/start, wall time): the wall instant of simulated time 0, ns since the UNIX epoch."""
    version, kind, unix_ns = struct.unpack("<BBQ", b)  # struct.error unless exactly 10 bytes
    if version != VERSION or kind != 0x12:
        raise DecodeError(f"not a Start: version {version}, kind {kind:#x}")
    return dict(unix_ns=unix_ns)


def decode_passed(b):
    """Passed (clock/passed, virtual time): every live peer has stepped every instant before t_ns."""
    version, kind, t_ns = struct.unpack("<BBQ", b)  # struct.error unless exactly 10 bytes
    if version != VERSION or kind != 0x15:
        raise DecodeError(f"not a Passed: version {version}, kind {kind:#x}")
    return dict(t_ns=t_ns)


# --- the run id (docs/wire.md, "Envelope") ----------------------------------------------------------

MASK64 = (1 << 64) - 1


def splitmix64(z):
    z = (z + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def run_id(run_name):
    """The run_id every envelope of the run `run_name` (the <run> of its keys) carries."""
    h = 0xCBF29CE484222325  # FNV-1a, 64 bits, over the name's bytes
    for byte in run_name.encode():
        h = ((h ^ byte) * 0x100000001B3) & MASK64
    return splitmix64(splitmix64(0) ^ h)


# --- by key (docs/wire.md, "Key expressions") -------------------------------------------------------


def decode_sample(key, payload):
    """A sample on `teleswarm/<run>/...`: (run, family, peer(s) in the key, decoded payload)."""
    chunks = key.split("/")
    if len(chunks) < 3 or chunks[0] != "teleswarm":
        raise DecodeError("not a teleswarm key")
    run, rest = chunks[1], chunks[2:]
    if rest[0] == "obs" and len(rest) == 2:
        return run, "obs", rest[1:], decode_obs_sample(payload)
    if (rest[0], len(rest)) in (("tx", 3), ("rx", 2)):  # tx/<src>/<dst>, rx/<dst>
        return run, rest[0], rest[1:], decode_envelope(payload)
    if len(rest) == 3 and rest[:2] in (["view", "grant"], ["clock", "tick"]):  # .../<peer>
        return run, "grant", rest[2:], decode_grant(payload)
    if len(rest) == 3 and rest[:2] in (["view", "done"], ["clock", "done"]):
        return run, "done", rest[2:], decode_done(payload)
    if rest == ["clock", "start"]:
        return run, "start", [], decode_start(payload)
    if rest == ["clock", "passed"]:
        return run, "passed", [], decode_passed(payload)
    if rest == ["clock", "end"]:
        if len(payload) != 0:
            raise DecodeError(f"clock/end with {len(payload)} bytes, expected none")
        return run, "end", [], None
    raise DecodeError("a key docs/wire.md does not list")


# --- zenoh.ext.z_deserialize, the other way to read the fixed-size envelopes ------------------------


def z_deserialize_envelope(payload):
    """Body tags 0, 1, 2 read with zenoh-ext's deserializer, as a zenoh-ext tuple of the same fields."""
    from zenoh.ext import Float64, UInt8, UInt16, UInt64, z_deserialize

    v3 = tuple[Float64, Float64, Float64]
    head = (UInt8, UInt64, UInt8, UInt16, UInt64, UInt64, UInt8)
    bodies = {0: (UInt16, v3, v3, v3, Float64), 1: (v3,), 2: (v3,)}  # UavState; MasterCommand; LeaderFeedback
    sizes = {0: 111, 1: 53, 2: 53}  # z_deserialize ignores bytes left over: check the length yourself
    b = payload.to_bytes()
    if len(b) < 29 or b[0] != VERSION or b[28] not in bodies or len(b) != sizes[b[28]]:
        raise DecodeError(f"{len(b)} bytes, not a version-{VERSION} envelope of body tag 0, 1 or 2")
    return z_deserialize(tuple[head + bodies[b[28]]], payload)


# --- a summary.json figure from the wire (docs/summary.md) ------------------------------------------


def tracking_corr(v, c):
    """leader_velocity_tracking_corr: the leader's velocities v_k against its commanded velocities c_k."""
    n = len(v)
    v_mean = [sum(x[a] for x in v) / n for a in range(3)]
    c_mean = [sum(x[a] for x in c) / n for a in range(3)]
    num = sv = sc = 0.0
    for vk, ck in zip(v, c):  # each axis's own mean removed, then the three axes pooled
        dv = [vk[a] - v_mean[a] for a in range(3)]
        dc = [ck[a] - c_mean[a] for a in range(3)]
        num += dv[0] * dc[0] + dv[1] * dc[1] + dv[2] * dc[2]
        sv += dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
        sc += dc[0] * dc[0] + dc[1] * dc[1] + dc[2] * dc[2]
    return num / math.sqrt(sv * sc) if sv > 0 and sc > 0 else None  # null: a velocity never varied


def plain_pearson(x, y):
    """A plain Pearson correlation of two sequences of numbers, one mean each."""
    mx, my = sum(x) / len(x), sum(y) / len(y)
    num = sum((a - mx) * (b - my) for a, b in zip(x, y))
    den = sum((a - mx) ** 2 for a in x) * sum((b - my) ** 2 for b in y)
    return num / math.sqrt(den) if den > 0 else None


# --- listening ---------------------------------------------------------------------------------------


class Tally:
    """What the listener decoded, for its report."""

    def __init__(self, keep, align_ns):
        self.keep, self.align_ns = keep, align_ns
        self.counts = dict(obs=0, tx=0, rx=0, grant=0, done=0, passed=0, start=0, end=0)
        self.passed_ns = []  # every clock/passed, in the order heard
        self.messages = 0  # every payload, and every envelope a Grant or Done carries
        self.bodies = {}  # body name -> envelopes decoded, on any key
        self.runs, self.run_ids, self.errors = set(), set(), []
        self.obs_per_peer, self.last_obs, self.last_aligned = {}, {}, {}
        self.sent = {}  # "src->dst" -> envelopes carried in src's Dones (tx in wall time)
        self.queried_sent = {}  # src -> the Dones' `queried` counts
        self.delivered = {}  # "src->dst" -> carried deliveries in dst's Grants (rx in wall time)
        self.queried_delivered = {}  # "src->dst" -> queried deliveries in dst's Grants
        self.grants_per_peer, self.dones_per_peer = {}, {}
        self.granted_ns = {}  # peer -> the sum of its Grants' to_ns - from_ns
        self.first_envelopes = {}  # src -> its first few envelopes
        self.first_named = {}  # peer -> its first few queried deliveries: [from_ns, to_ns, at_ns, src, seq]
        self.first_dones = {}  # peer -> its first few Dones: [t_ns, count, queried]
        self.z_checked = 0
        self.leader = []  # (t_ns, velocity, commanded velocity) of every sample that carries one
        self.kept = {}  # family -> its first 200 (key, payload), for --fuzz

    def error(self, key, e, payload):
        if len(self.errors) >= 20:
            self.errors[-1] = f"... and more ({key}: {e})"
            return
        shown = payload[:32].hex() + ("..." if len(payload) > 32 else "")
        self.errors.append(f"{key}: {type(e).__name__}: {e} (payload {shown})")

    def envelope(self, env, link, counts, carried=True):
        self.messages += carried  # an envelope on tx or rx is its sample, already counted
        self.run_ids.add(env["run_id"])
        self.bodies[env["body"]] = self.bodies.get(env["body"], 0) + 1
        counts[link] = counts.get(link, 0) + 1
        kept = self.first_envelopes.setdefault(env["src"], [])
        if len(kept) < self.keep:
            kept.append({k: env.get(k) for k in ("src", "dst", "seq", "sent_at_ns", "body", "position_m")})

    def obs(self, peer, o):
        if o["peer"] != peer:
            raise DecodeError(f"the observation of {o['peer']} on the key of {peer}")
        self.obs_per_peer[peer] = self.obs_per_peer.get(peer, 0) + 1
        if "commanded_velocity_m_s" in o:
            self.leader.append((o["t_ns"], o["velocity_m_s"], o["commanded_velocity_m_s"]))
        shown = {"t_ns": o["t_ns"], "position_m": o.get("position_m", o.get("stylus_position_m")), "energy": o["energy"]}
        if peer not in self.last_obs or o["t_ns"] >= self.last_obs[peer]["t_ns"]:
            self.last_obs[peer] = shown
        if o["t_ns"] % self.align_ns == 0 and (peer not in self.last_aligned or o["t_ns"] >= self.last_aligned[peer]["t_ns"]):
            self.last_aligned[peer] = shown

    def take(self, key, payload, z_check):
        run, family, peers, msg = decode_sample(key, payload)
        kept = self.kept.setdefault(family, [])
        if len(kept) < 200:
            kept.append((key, payload))
        self.messages += 1
        self.runs.add(run)
        self.counts[family] += 1
        if family == "obs":
            self.obs(peers[0], msg)
        elif family in ("tx", "rx"):
            msg["dst"] = peers[-1]
            if family == "tx" and msg["src"] != peers[0]:
                raise DecodeError(f"an envelope from {msg['src']} on the key of {peers[0]}")
            self.envelope(msg, f"{msg['src']}->{msg['dst']}", self.sent if family == "tx" else self.delivered, False)
            if self.z_checked < z_check and msg["body"] in ("UavState", "MasterCommand", "LeaderFeedback"):
                import zenoh

                self.z_check(zenoh.ZBytes(payload), msg)
        elif family == "grant":
            p = peers[0]
            self.grants_per_peer[p] = self.grants_per_peer.get(p, 0) + 1
            self.granted_ns[p] = self.granted_ns.get(p, 0) + msg["to_ns"] - msg["from_ns"]
            for d in msg["deliveries"]:
                if "envelope" in d:
                    d["envelope"]["dst"] = p
                    self.envelope(d["envelope"], f"{d['envelope']['src']}->{p}", self.delivered)
                else:
                    link = f"{d['src']}->{p}"
                    self.queried_delivered[link] = self.queried_delivered.get(link, 0) + 1
                    named = self.first_named.setdefault(p, [])
                    if len(named) < self.keep:
                        named.append([msg["from_ns"], msg["to_ns"], d["at_ns"], d["src"], d["seq"]])
        elif family == "passed":
            self.passed_ns.append(msg["t_ns"])
        elif family == "done":
            p = peers[0]
            self.dones_per_peer[p] = self.dones_per_peer.get(p, 0) + 1
            self.queried_sent[p] = self.queried_sent.get(p, 0) + msg["queried"]
            firsts = self.first_dones.setdefault(p, [])
            if len(firsts) < self.keep:
                firsts.append([msg["t_ns"], len(msg["sent"]), msg["queried"]])
            for env in msg["sent"]:
                if env["src"] != p:
                    raise DecodeError(f"an envelope from {env['src']} in the Done of {p}")
                self.envelope(env, f"{p}->{env['dst']}", self.sent)
            if self.z_checked < z_check:
                import zenoh

                for raw, env in zip(done_envelope_bytes(payload), msg["sent"]):
                    if env["body"] in ("UavState", "MasterCommand", "LeaderFeedback"):
                        self.z_check(zenoh.ZBytes(raw), env)

    def z_check(self, payload, env):
        """The zenoh-ext deserializer reads the same fields as `struct`."""
        fields = z_deserialize_envelope(payload)
        if fields[4] != env["seq"] or fields[5] != env["sent_at_ns"]:
            raise DecodeError(f"z_deserialize read seq {fields[4]}, sent_at_ns {fields[5]}")
        self.z_checked += 1

    def report(self, why):
        leader = sorted(self.leader, key=lambda x: x[0])
        v, c = [x[1] for x in leader], [x[2] for x in leader]
        corr = tracking_corr(v, c) if len(leader) >= 2 else None
        plain = plain_pearson([a for x in v for a in x], [a for x in c for a in x]) if len(leader) >= 2 else None
        return {
            "ended_by": why,
            "runs": sorted(self.runs),
            "run_ids": sorted(self.run_ids),
            "run_id_of_name": {r: run_id(r) for r in sorted(self.runs)},
            "counts": self.counts,
            "messages": self.messages,
            "bodies": self.bodies,
            "obs_per_peer": self.obs_per_peer,
            "grants_per_peer": self.grants_per_peer,
            "dones_per_peer": self.dones_per_peer,
            "granted_ns": self.granted_ns,
            "sent": self.sent,
            "queried_sent": self.queried_sent,
            "delivered": self.delivered,
            "queried_delivered": self.queried_delivered,
            "last_obs": dict(sorted(self.last_obs.items())),
            "last_obs_aligned": dict(sorted(self.last_aligned.items())),
            "envelopes": dict(sorted(self.first_envelopes.items())),
            "named": dict(sorted(self.first_named.items())),
            "first_dones": dict(sorted(self.first_dones.items())),
            "passed_ns": self.passed_ns,
            "z_deserialize_checked": self.z_checked,
            "leader_samples": len(leader),
            "leader_velocity_tracking_corr": corr,
            "plain_pearson_of_the_concatenated_axes": plain,
            "errors": self.errors,
        }


def done_envelope_bytes(done):
    """The bytes of each envelope a (decoded, so valid) Done carries, in order."""
    off = DONE_HEAD.size
    for _ in range(struct.unpack_from("<I", done, 22)[0]):
        (n,) = struct.unpack_from("<I", done, off + 3)
        yield done[off + 7 : off + 7 + n]
        off += 7 + n


def fuzz(samples, n, seed=1):
    """Mutates `n` of the (key, payload) samples heard (a byte overwritten, inserted, or the payload
    cut short) and decodes them: the page says what to reject, and a rejection must be a
    `DecodeError` or a `struct.error`, never another exception. Returns the counts."""
    import random

    rnd = random.Random(seed)
    out = dict(accepted=0, rejected=0, other=[])
    for _ in range(n if samples else 0):
        key, payload = rnd.choice(samples)
        b, op = bytearray(payload), rnd.randrange(3)
        if op == 0 and b:
            b[rnd.randrange(len(b))] = rnd.randrange(256)
        elif op == 1:
            b.insert(rnd.randrange(len(b) + 1), rnd.randrange(256))
        else:
            b = b[: rnd.randrange(len(b))] if b else b
        try:
            decode_sample(key, bytes(b))
            out["accepted"] += 1
        except (DecodeError, struct.error):
            out["rejected"] += 1
        except Exception as e:  # a decoder defect: the page's rules do not cover this input
            if len(out["other"]) < 10:
                out["other"].append(f"{key}: {type(e).__name__}: {e} ({bytes(b)[:32].hex()})")
    return out


def open_session(listen, connect):
    """A Zenoh session that listens on `listen` and connects to `connect` (lists of endpoints)."""
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("scouting/multicast/enabled", "false")  # as teleswarm: endpoints are explicit
    return zenoh.open(config)


# Not clock/tick/* nor clock/done/*: those are sent with Block congestion control, and a slow
# subscriber there would hold the run's clock back (docs/wire.md, "A slow observer").
OBSERVER_KEYS = ["obs/*", "tx/*/*", "rx/*", "view/*/*", "clock/passed", "clock/start", "clock/end"]


def subscribe(session, run, on_sample):
    """Subscribes `on_sample(sample)` to what an observer of the run `run` hears ("*": any run)."""
    return [session.declare_subscriber(f"teleswarm/{run}/{k}", on_sample) for k in OBSERVER_KEYS]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", action="append", default=[], help="endpoint to listen on (repeatable)")
    ap.add_argument("--connect", action="append", default=[], help="endpoint to connect to (repeatable)")
    ap.add_argument("--run", default="*", help="the run's name, the <run> of its keys (default: any run)")
    ap.add_argument("--seconds", type=float, default=900.0, help="give up after this long in all")
    ap.add_argument("--idle", type=float, default=10.0, help="the run is over after this long without a sample")
    ap.add_argument("--grace", type=float, default=1.0, help="keep listening this long after clock/end")
    ap.add_argument("--keep", type=int, default=3, help="envelopes to report per source")
    ap.add_argument("--align-ns", type=int, default=20_000_000, help="also report the last obs at a multiple of this")
    ap.add_argument("--z-check", type=int, default=100, help="cross-check this many envelopes with z_deserialize")
    ap.add_argument("--stall-ms", type=float, default=0.0, help="sleep this long in every sample's callback")
    ap.add_argument("--fuzz", type=int, default=0, help="after the run, decode this many mutations of what it heard")
    ap.add_argument("--example", action="store_true", help="decode docs/wire.md's example envelope, and exit")
    args = ap.parse_args()
    if args.example:
        example()
        return 0
    if not args.listen and not args.connect:
        ap.error("give --listen or --connect")

    inbox = queue.SimpleQueue()

    def on_sample(sample):
        # On a Zenoh thread: copy the bytes out and hand them over; the main thread decodes.
        inbox.put((str(sample.key_expr), sample.payload.to_bytes()))
        if args.stall_ms > 0:
            time.sleep(args.stall_ms / 1000.0)

    tally = Tally(args.keep, args.align_ns)

    def take(key, payload):
        try:
            tally.take(key, payload, args.z_check)
        except (DecodeError, struct.error, IndexError) as e:
            tally.error(key, e, payload)

    started = time.monotonic()
    why = "timeout"
    with open_session(args.listen, args.connect) as session:
        subs = subscribe(session, args.run, on_sample)
        print("ready", flush=True)
        heard_any, last_heard, end_at = False, time.monotonic(), None
        while True:
            now = time.monotonic()
            if now - started > args.seconds:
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
            heard_any, last_heard = True, time.monotonic()
            take(key, payload)
            if key.endswith("/clock/end") and end_at is None:
                end_at = time.monotonic() + args.grace
        for s in subs:
            s.undeclare()
    while not inbox.empty():  # what was queued when we stopped listening
        take(*inbox.get())
    report = tally.report(why)
    report["fuzz"] = fuzz([kp for kept in tally.kept.values() for kp in kept], args.fuzz)
    print(json.dumps(report), flush=True)
    if tally.errors or report["fuzz"]["other"]:
        return 1
    return 0 if tally.messages else 2


if __name__ == "__main__":
    sys.exit(main())
