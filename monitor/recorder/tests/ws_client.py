#!/usr/bin/env python3
"""A Foxglove WebSocket client (PyPI `websockets`) for the recorder's live view. It speaks the
v1 protocol of foxglove/ws-protocol and offers both of its subprotocol names:
`foxglove.websocket.v1` (the ws-protocol spec's) and `foxglove.sdk.v1` (the same v1 messages as
the Foxglove SDK's server names them; SDK 0.30 accepts only this one). It connects, waits for
TOPIC to be advertised, subscribes, decodes COUNT binary message frames (opcode 0x01, u32
subscription id, u64 log time in ns, JSON payload) and prints one JSON object on stdout:

    {"server_name", "subprotocol", "advertised": [TOPIC...], "topic", "schema_name",
     "schema_encoding", "message_encoding", "messages", "seqs", "log_time_is_publish_realtime_ns"}

"subscribed" goes to stderr once the subscription is sent (the test starts the emulator then).
Exit 0 when COUNT messages arrived within TIMEOUT_S, 1 otherwise.
Usage: ws_client.py PORT TOPIC COUNT TIMEOUT_S
"""

import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
MESSAGE_DATA = 0x01


def main(port, topic, count, timeout_s):
    deadline = time.monotonic() + timeout_s
    out = {"topic": topic, "messages": 0, "seqs": [], "advertised": []}
    log_time_ok = True
    with connect(
        f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=timeout_s
    ) as ws:
        out["subprotocol"] = ws.subprotocol
        channel = None
        subscription_id = 7
        while time.monotonic() < deadline and out["messages"] < count:
            try:
                frame = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            except (TimeoutError, ConnectionClosed):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    out["server_name"] = msg.get("name")
                elif msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        out["advertised"].append(ch["topic"])
                        if ch["topic"] == topic and channel is None:
                            channel = ch
                            out["schema_name"] = ch.get("schemaName")
                            out["schema_encoding"] = ch.get("schemaEncoding")
                            out["message_encoding"] = ch.get("encoding")
                            json.loads(ch["schema"])  # the JSON Schema parses
                            ws.send(
                                json.dumps(
                                    {
                                        "op": "subscribe",
                                        "subscriptions": [
                                            {"id": subscription_id, "channelId": ch["id"]}
                                        ],
                                    }
                                )
                            )
                            print("subscribed", file=sys.stderr, flush=True)
                continue
            if len(frame) < 13 or frame[0] != MESSAGE_DATA:
                continue
            sub, log_time_ns = struct.unpack_from("<IQ", frame, 1)
            if sub != subscription_id:
                continue
            value = json.loads(frame[13:])
            out["messages"] += 1
            out["seqs"].append(value["seq"])
            # The log time is the wall-clock publish time (CLOCK_REALTIME).
            if value.get("publish_realtime_ns", log_time_ns) != log_time_ns:
                log_time_ok = False
    out["log_time_is_publish_realtime_ns"] = log_time_ok
    print(json.dumps(out))
    return 0 if out["messages"] >= count else 1


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit("usage: ws_client.py PORT TOPIC COUNT TIMEOUT_S")
    sys.exit(main(int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), float(sys.argv[4])))
