"""Reads fluttersim MCAP logs with the third-party `mcap` reader and validates every message
against its channel's JSON Schema (jsonschema). Usage: check_mcap.py FILE [FILE ...]

Checks: CRCs, summary and statistics present, message count equals the statistics, log times
non-decreasing, every payload a JSON object valid against its schema, no null anywhere, the
program/model/settings metadata present. Exits non-zero on the first failure.
"""

import json
import sys

import jsonschema
from mcap.reader import make_reader


def has_null(v):
    if v is None:
        return True
    if isinstance(v, dict):
        return any(has_null(x) for x in v.values())
    if isinstance(v, list):
        return any(has_null(x) for x in v)
    return False


def check(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary"
        validators = {}
        count, last = 0, -1
        topics = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if channel.id not in validators:
                validators[channel.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            payload = json.loads(message.data)
            assert isinstance(payload, dict), channel.topic
            assert not has_null(payload), f"null in {channel.topic}"
            validators[channel.id].validate(payload)
            assert message.log_time >= last, "log times decrease"
            last = message.log_time
            count += 1
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
        assert count == summary.statistics.message_count, (count, summary.statistics.message_count)
        names = {m.name for m in reader.iter_metadata()}
        assert {"program", "model", "settings"} <= names, names
    print(f"{path}: {count} messages valid on {len(topics)} topics {sorted(topics)}")


if __name__ == "__main__":
    for p in sys.argv[1:]:
        check(p)
    print(f"{len(sys.argv) - 1} passed, 0 failed")
