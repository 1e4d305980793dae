#!/usr/bin/env python3
"""Reads a recorder MCAP file with the `mcap` package from PyPI (a reader the project did not
write) and prints what it found as one JSON object on stdout:

    {"library": "mcap 1.6.0",
     "channels": {TOPIC: {"schema_name", "schema_encoding", "message_encoding", "messages"}},
     "radar_seqs": [...], "estimate_seqs": {NAME: [...]},
     "log_time_ordered": true, "log_time_ordered_across_topics": true,
     "first_log_time": NS, "last_log_time": NS, "pose_timestamps_are_log_times": true,
     "json_errors": 0, "metadata": {NAME: {KEY: VALUE}}}

Every message of a JSON channel is decoded as JSON (json_errors counts failures; the scene's
protobuf channels are counted and their log times checked, see read_scene.py); radar and estimate seqs are
listed in the order the messages are stored. Log times are checked in the order the messages
are stored, per topic and across all topics, and a Foxglove pose's `timestamp` against its log
time. Usage: read_mcap.py FILE.mcap
"""

import json
import sys

from mcap.reader import make_reader
import mcap


def main(path):
    channels = {}
    radar_seqs = []
    estimate_seqs = {}
    json_errors = 0
    last_log_time = {}
    ordered = True
    ordered_across = True
    previous_any = None
    first_log_time = None
    pose_times_ok = True
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if first_log_time is None:
                first_log_time = message.log_time
            if previous_any is not None and message.log_time < previous_any:
                ordered_across = False
            previous_any = message.log_time
            entry = channels.setdefault(
                channel.topic,
                {
                    "schema_name": schema.name if schema else "",
                    "schema_encoding": schema.encoding if schema else "",
                    "message_encoding": channel.message_encoding,
                    "messages": 0,
                },
            )
            entry["messages"] += 1
            if channel.message_encoding == "json":
                value = None
                if schema is not None:
                    try:
                        json.loads(schema.data)
                    except ValueError:
                        json_errors += 1
                try:
                    value = json.loads(message.data)
                except ValueError:
                    json_errors += 1
                if value is not None:
                    stamp = value.get("timestamp") if isinstance(value, dict) else None
                    if isinstance(stamp, dict):
                        if stamp["sec"] * 1_000_000_000 + stamp["nsec"] != message.log_time:
                            pose_times_ok = False
                    if channel.topic == "/radar":
                        radar_seqs.append(value["seq"])
                    elif channel.topic.startswith("/estimate/"):
                        estimate_seqs.setdefault(value["name"], []).append(value["seq"])
            # Within a topic, the log time (publish time) must not go backwards.
            previous = last_log_time.get(channel.topic)
            if previous is not None and message.log_time < previous:
                ordered = False
            last_log_time[channel.topic] = message.log_time
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    print(
        json.dumps(
            {
                "library": "mcap " + getattr(mcap, "__version__", "?"),
                "channels": channels,
                "radar_seqs": radar_seqs,
                "estimate_seqs": estimate_seqs,
                "log_time_ordered": ordered,
                "log_time_ordered_across_topics": ordered_across,
                "first_log_time": first_log_time,
                "last_log_time": previous_any,
                "pose_timestamps_are_log_times": pose_times_ok,
                "json_errors": json_errors,
                "metadata": metadata,
            }
        )
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: read_mcap.py FILE.mcap")
    main(sys.argv[1])
