#!/usr/bin/env python3
"""A Foxglove WebSocket client on the standard library alone, for tools/live_cost.sh: connects to
ADDR (retrying until the server is up), subscribes to every channel advertised, reads until the
server closes, and prints what it got as one JSON line."""
import base64, json, os, socket, struct, sys, time


def connect(addr):
    host, port = addr.rsplit(":", 1)
    for _ in range(6000):
        try:
            s = socket.create_connection((host, int(port)))
            break
        except OSError:
            time.sleep(0.01)
    else:
        sys.exit(f"no live view at {addr}")
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n").encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        buf += s.recv(4096)
    head, rest = buf.split(b"\r\n\r\n", 1)
    if b" 101 " not in head.split(b"\r\n")[0] or b"foxglove.websocket.v1" not in head:
        sys.exit(f"handshake refused: {head!r}")
    return s, rest


def send_text(s, text):
    data, mask = text.encode(), os.urandom(4)
    n = len(data)
    head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
                            if n < 65536 else bytes([0x80 | 127]) + struct.pack(">Q", n))
    s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def frames(s, buf):
    """(opcode, payload) of each frame the server sends (unmasked, unfragmented)."""
    def need(k):
        nonlocal buf
        while len(buf) < k:
            chunk = s.recv(1 << 16)
            if not chunk:
                raise EOFError
            buf += chunk
    while True:
        try:
            need(2)
            op, n, at = buf[0] & 0x0F, buf[1] & 0x7F, 2
            if n == 126:
                need(4)
                n, at = struct.unpack(">H", buf[2:4])[0], 4
            elif n == 127:
                need(10)
                n, at = struct.unpack(">Q", buf[2:10])[0], 10
            need(at + n)
        except EOFError:
            return
        payload, buf = buf[at:at + n], buf[at + n:]
        yield op, payload
        if op == 8:
            return


def main():
    s, rest = connect(sys.argv[1])
    got = {"messages": 0, "bytes": 0, "channels": 0, "time_frames": 0}
    for op, payload in frames(s, rest):
        if op == 1:
            msg = json.loads(payload)
            if msg["op"] == "advertise":
                subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                got["channels"] += len(subs)
                send_text(s, json.dumps({"op": "subscribe", "subscriptions": subs}))
        elif op == 2 and payload[:1] == b"\x01":
            got["messages"] += 1
            got["bytes"] += len(payload)
        elif op == 2 and payload[:1] == b"\x02":
            got["time_frames"] += 1
    print(json.dumps(got))


main()
