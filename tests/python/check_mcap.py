"""Decodes every message of every channel of fluttersim MCAP logs with third-party decoders.

Usage: check_mcap.py FILE [FILE ...]

- The file: CRCs valid, summary and statistics present, message count equal to the statistics,
  log times non-decreasing, the program/model/settings metadata present.
- Protobuf channels (Foxglove's own messages): decoded with `mcap-protobuf-support`, and the
  schema's descriptors are the official ones of `foxglove-schemas-protobuf` (every field of the
  official message, with its number, type and label, is in the logged descriptor).
- JSON channels: every payload a JSON object with no null, valid against its JSON Schema
  (`jsonschema`), and the schema within what Foxglove's own JSON-Schema parser reads
  (`parseJsonSchema` of the Foxglove app and Lichtblick): every object has `properties`, no
  `$ref`, no union types (`["number", "null"]`, anyOf/oneOf/allOf), no arrays of arrays.
Exits non-zero on the first failure.
"""

import importlib
import json
import sys

import jsonschema
from google.protobuf import descriptor_pb2
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


class JsonDecoderFactory(McapDecoderFactory):
    """JSON messages: the payload parsed by Python's json."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def has_null(v):
    if v is None:
        return True
    if isinstance(v, dict):
        return any(has_null(x) for x in v.values())
    if isinstance(v, list):
        return any(has_null(x) for x in v)
    return False


def foxglove_parser_problems(schema, at="$"):
    """What Foxglove's JSON-Schema parser cannot read, in our own words of its rules."""
    out = []
    if not isinstance(schema, dict):
        return [f"{at}: not an object"]
    for key in ("$ref", "anyOf", "oneOf", "allOf"):
        if key in schema:
            out.append(f"{at}: {key}")
    t = schema.get("type")
    if isinstance(t, list):
        out.append(f"{at}: union type {t}")
    elif t == "object":
        props = schema.get("properties")
        if not isinstance(props, dict):
            out.append(f"{at}: object without properties")
        else:
            for k, v in props.items():
                out += foxglove_parser_problems(v, f"{at}.{k}")
    elif t == "array":
        items = schema.get("items")
        if not isinstance(items, dict):
            out.append(f"{at}: array without items")
        else:
            if items.get("type") == "array":
                out.append(f"{at}: array of arrays")
            out += foxglove_parser_problems(items, f"{at}[]")
    elif t is None:
        out.append(f"{at}: no type")
    return out


def fields_of(proto_file):
    """{message: {field: (number, type, label, type_name)}} of a FileDescriptorProto."""
    out = {}
    for m in proto_file.message_type:
        out[f"{proto_file.package}.{m.name}"] = {
            f.name: (f.number, f.type, f.label, f.type_name) for f in m.field
        }
    return out


def check_official_descriptors(schema):
    """Every foxglove/*.proto file in the logged descriptor set against the official package."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    checked = 0
    for f in fds.file:
        if not f.name.startswith("foxglove/"):
            continue
        stem = f.name.removeprefix("foxglove/").removesuffix(".proto")
        module = importlib.import_module(f"foxglove_schemas_protobuf.{stem}_pb2")
        official = descriptor_pb2.FileDescriptorProto()
        module.DESCRIPTOR.CopyToProto(official)
        ours, theirs = fields_of(f), fields_of(official)
        for message, fields in theirs.items():
            assert message in ours, f"{schema.name}: {message} missing from the logged descriptor"
            for name, spec in fields.items():
                assert ours[message].get(name) == spec, (
                    f"{schema.name}: {message}.{name} is {ours[message].get(name)}, "
                    f"officially {spec}"
                )
        checked += 1
    assert checked > 0, f"{schema.name}: no foxglove/*.proto in its descriptor set"
    return checked


def check(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory(), JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary"
        validators = {}
        count, last = 0, -1
        topics = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if channel.id not in validators:
                if channel.message_encoding == "protobuf":
                    assert schema.encoding == "protobuf", channel.topic
                    assert schema.name.startswith("foxglove."), schema.name
                    validators[channel.id] = ("protobuf", check_official_descriptors(schema))
                else:
                    assert schema.encoding == "jsonschema", channel.topic
                    assert channel.message_encoding == "json", channel.topic
                    s = json.loads(schema.data)
                    problems = foxglove_parser_problems(s)
                    assert not problems, f"{channel.topic}: Foxglove cannot read {problems}"
                    validators[channel.id] = ("json", jsonschema.Draft202012Validator(s))
            kind, validator = validators[channel.id]
            if kind == "json":
                payload = decoded
                assert isinstance(payload, dict), channel.topic
                assert not has_null(payload), f"null in {channel.topic}"
                validator.validate(payload)
            else:
                # decoded by mcap-protobuf-support from the logged descriptor: a message object
                assert decoded.ByteSize() == len(message.data), channel.topic
            assert message.log_time >= last, "log times decrease"
            last = message.log_time
            count += 1
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
        assert count == summary.statistics.message_count, (count, summary.statistics.message_count)
        names = {m.name for m in reader.iter_metadata()}
        assert {"program", "model", "settings"} <= names, names
    print(f"{path}: {count} messages decoded on {len(topics)} topics {sorted(topics)}")


if __name__ == "__main__":
    for p in sys.argv[1:]:
        check(p)
    print(f"{len(sys.argv) - 1} passed, 0 failed")
