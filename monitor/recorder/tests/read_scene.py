#!/usr/bin/env python3
"""Decodes the protobuf channels of a recorder MCAP file with PyPI's `mcap-protobuf-support` (a
decoder the project did not write: it builds the message classes from the schema's
FileDescriptorSet) and prints what it found as one JSON object on stdout:

    {"messages": {TOPIC: N}, "entity_ids": {TOPIC: [ID, ...]},
     "ellipse_points": {TOPIC: N}, "spheres": {TOPIC: N}, "cube_sizes": [[X, Y, Z], ...],
     "timestamps_are_log_times": true}

`entity_ids` are those of the last message of each topic that had entities, `ellipse_points`
the points of the largest line, `spheres` the most spheres in one message, `cube_sizes` the
distinct sizes of every cube. Usage: read_scene.py FILE.mcap
"""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def stamp_ns(t):
    return t.seconds * 1_000_000_000 + t.nanos


def main(path):
    messages = {}
    entity_ids = {}
    ellipse_points = {}
    spheres = {}
    cube_sizes = set()
    stamps_ok = True
    factory = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding != "protobuf":
                continue
            if channel.id not in decoders:
                decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            decoded = decoders[channel.id](message.data)
            topic = channel.topic
            messages[topic] = messages.get(topic, 0) + 1
            if schema.name == "foxglove.FrameTransforms":
                for t in decoded.transforms:
                    stamps_ok &= stamp_ns(t.timestamp) == message.log_time
                continue
            if decoded.entities:
                entity_ids[topic] = [e.id for e in decoded.entities]
            for e in decoded.entities:
                stamps_ok &= stamp_ns(e.timestamp) == message.log_time
                for c in e.cubes:
                    cube_sizes.add((c.size.x, c.size.y, c.size.z))
                for line in e.lines:
                    ellipse_points[topic] = max(ellipse_points.get(topic, 0), len(line.points))
                spheres[topic] = max(spheres.get(topic, 0), len(e.spheres))
            for d in decoded.deletions:
                stamps_ok &= stamp_ns(d.timestamp) == message.log_time
    print(
        json.dumps(
            {
                "messages": messages,
                "entity_ids": entity_ids,
                "ellipse_points": ellipse_points,
                "spheres": spheres,
                "cube_sizes": sorted(cube_sizes),
                "timestamps_are_log_times": stamps_ok,
            }
        )
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: read_scene.py FILE.mcap")
    main(sys.argv[1])
