#!/usr/bin/env python3
"""Reads a ROS 2 bag written by `recorder-export rosbag2` with PyPI's `rosbags` (a pure-Python
reader the project did not write: it parses metadata.yaml, the MCAP storage, the `ros2msg`
definitions of the bag and the CDR of every message) and prints what it found as one JSON object
on stdout:

    {"types": {TOPIC: TYPE}, "messages": {TOPIC: N}, "truth_x": [...], "truth_stamps": [NS...],
     "log_times": {TOPIC: [NS...]}, "estimate_cov": [[c0, c7, c35], ...],
     "radar_ranges": [[...], ...], "scan_returns": [N, ...], "track_ids": [[...], ...],
     "track_sizes": [[x, y, z], ...], "marker_texts": [[...], ...], "marker_actions": [[...], ...],
     "humble_decoded": N, "humble_errors": [...]}

The messages are decoded with the definitions the bag carries; those of a type that rosbags'
own ROS 2 Humble store knows (geometry_msgs, visualization_msgs) are decoded with the store's
definitions too (humble_decoded counts them, humble_errors lists the failures), so the bag's
definitions and CDR are the standard ones.

Usage: read_rosbag.py DIR
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def stamp(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def main(path):
    out = {
        "types": {}, "messages": {}, "truth_x": [], "truth_stamps": [], "log_times": {},
        "estimate_cov": [], "radar_ranges": [], "scan_returns": [], "track_ids": [],
        "track_sizes": [], "marker_texts": [], "marker_actions": [],
        "humble_decoded": 0, "humble_errors": [],
    }
    store = get_typestore(Stores.EMPTY)
    humble = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([Path(path)], default_typestore=store) as reader:
        for c in reader.connections:
            out["types"][c.topic] = c.msgtype
        for connection, log_time, raw in reader.messages():
            topic = connection.topic
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype in humble.fielddefs:
                try:
                    humble.deserialize_cdr(raw, connection.msgtype)
                    out["humble_decoded"] += 1
                except Exception as exc:  # noqa: BLE001 (reported, not raised)
                    out["humble_errors"].append(f"{topic}: {exc}")
            out["messages"][topic] = out["messages"].get(topic, 0) + 1
            out["log_times"].setdefault(topic, []).append(log_time)
            if topic == "/truth":
                out["truth_x"].append(msg.pose.position.x)
                out["truth_stamps"].append(stamp(msg.header))
            elif topic.startswith("/estimate/"):
                cov = msg.pose.covariance
                out["estimate_cov"].append([float(cov[0]), float(cov[7]), float(cov[35])])
            elif topic == "/radar":
                out["radar_ranges"].append([float(r.range) for r in msg.returns])
            elif topic == "/scan":
                out["scan_returns"].append(len(msg.returns))
            elif topic.startswith("/tracks/"):
                out["track_ids"].append(
                    [int.from_bytes(bytes(t.uuid.uuid[:8]), "little") for t in msg.tracks]
                )
                out["track_sizes"] += [[t.size.x, t.size.y, t.size.z] for t in msg.tracks]
            elif topic.startswith("/markers/"):
                out["marker_texts"].append([m.text for m in msg.markers if m.text])
                out["marker_actions"].append([int(m.action) for m in msg.markers])
    print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: read_rosbag.py DIR")
    main(sys.argv[1])
