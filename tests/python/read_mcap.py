"""Reads a run.mcap with the Python `mcap` package (tests/report.rs runs it): prints, as JSON,
the message count and schema name per topic and each UAV's last position from its /uav<N>/tf."""

import json
import sys

from mcap.reader import make_reader


def main(path):
    counts, schemas, last = {}, {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name if schema else None
            if channel.topic.endswith("/tf"):
                body = json.loads(message.data)
                p = body["translation"]
                last[body["child_frame_id"]] = [p["x"], p["y"], p["z"]]
    json.dump({"counts": counts, "schemas": schemas, "last_position": last}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
