#!/usr/bin/env python3
"""Reads a kestrel MCAP recording with the `mcap` Python package (PyPI) and checks it
against what the Rust test wrote: channels, schemas, encodings, message counts, the
`kestrel` metadata, the first image of each camera (decoded from the protobuf message,
by hand and, when the `protobuf` package is installed, through the schema's own
FileDescriptorSet), and the JSON pose messages.

Usage: check_mcap.py RECORDING.mcap EXPECTED.json
Exit status: 0 checked, 1 a check failed, 3 the `mcap` module is missing.
"""
import json
import sys

try:
    from mcap.reader import make_reader
except ImportError:
    print("check_mcap.py: the Python module `mcap` is not installed (pip install mcap)")
    sys.exit(3)


def varint(buf, pos):
    value, shift = 0, 0
    while True:
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, pos
        shift += 7


def proto_fields(buf):
    """Protobuf wire format -> {field number: value} (last one wins)."""
    out, pos = {}, 0
    while pos < len(buf):
        key, pos = varint(buf, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            out[field], pos = varint(buf, pos)
        elif wire == 5:
            out[field] = int.from_bytes(buf[pos:pos + 4], "little")
            pos += 4
        elif wire == 1:
            out[field] = int.from_bytes(buf[pos:pos + 8], "little")
            pos += 8
        elif wire == 2:
            n, pos = varint(buf, pos)
            out[field] = bytes(buf[pos:pos + n])
            pos += n
        else:
            raise AssertionError(f"unexpected wire type {wire}")
    return out


def timestamp_ns(buf):
    f = proto_fields(buf)
    return f.get(1, 0) * 1_000_000_000 + f.get(2, 0)


def protobuf_class(schema):
    """The message class built from the channel's FileDescriptorSet, or None."""
    try:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    except ImportError:
        return None
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    desc = pool.FindMessageTypeByName(schema.name)
    if hasattr(message_factory, "GetMessageClass"):
        return message_factory.GetMessageClass(desc)
    return message_factory.MessageFactory(pool).GetPrototype(desc)


def main():
    path, expected_path = sys.argv[1], sys.argv[2]
    with open(expected_path) as f:
        expected = json.load(f)
    checked_with_protobuf = False
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "no summary section"
        counts = summary.statistics.channel_message_counts
        channels = {ch.topic: ch for ch in summary.channels.values()}
        assert sorted(channels) == sorted(expected["channels"]), (sorted(channels), sorted(expected["channels"]))
        for topic, want in expected["channels"].items():
            ch = channels[topic]
            schema = summary.schemas.get(ch.schema_id)
            got = {
                "message_encoding": ch.message_encoding,
                "schema_name": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "count": counts.get(ch.id, 0),
            }
            assert got == want, f"{topic}: got {got}, expected {want}"
            if schema is not None and schema.encoding == "jsonschema":
                json.loads(schema.data)

        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata["kestrel"] == expected["metadata"], metadata

        first = {}
        poses = []
        annotations = []
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith("/camera/") and channel.topic not in first:
                first[channel.topic] = (schema, message)
            if channel.topic == "/kestrel/pose":
                poses.append(json.loads(message.data))
            if channel.topic in ("/pose", "/tf"):
                json.loads(message.data)
            if channel.topic.endswith("/annotations"):
                annotations.append(json.loads(message.data))

        for topic, want in expected["images"].items():
            schema, message = first[topic]
            with open(want["data_file"], "rb") as f:
                data = f.read()
            fields = proto_fields(message.data)
            assert message.log_time == want["t_ns"] == message.publish_time, topic
            assert timestamp_ns(fields[1]) == want["t_ns"], topic
            if schema.name == "foxglove.RawImage":
                got = (fields[2], fields[3], fields[4].decode(), fields[5], fields[7].decode())
                assert got == (want["width"], want["height"], want["encoding"], want["step"], want["frame_id"]), (topic, got)
                assert fields[6] == data, f"{topic}: decoded pixels differ from the frame"
            else:
                got = (fields[3].decode(), fields[4].decode())
                assert got == (want["format"], want["frame_id"]), (topic, got)
                assert fields[2] == data, f"{topic}: compressed bytes differ"
            cls = protobuf_class(schema)
            if cls is not None:
                msg = cls.FromString(message.data)
                assert msg.data == data, f"{topic}: protobuf-decoded data differ"
                assert msg.frame_id == want["frame_id"]
                assert msg.timestamp.seconds * 1_000_000_000 + msg.timestamp.nanos == want["t_ns"]
                if schema.name == "foxglove.RawImage":
                    assert (msg.width, msg.height, msg.encoding, msg.step) == (
                        want["width"], want["height"], want["encoding"], want["step"])
                else:
                    assert msg.format == want["format"]
                checked_with_protobuf = True

        assert poses == expected["poses"], "pose records differ"
        circles = sorted(len(a["circles"]) for a in annotations)
        assert circles == expected["annotation_circles"], (circles, expected["annotation_circles"])
    note = "with the protobuf package" if checked_with_protobuf else "protobuf package absent: wire format only"
    print(f"check_mcap.py: OK ({len(expected['channels'])} channels, {len(expected['images'])} images; {note})")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(f"check_mcap.py: FAILED: {e}")
        sys.exit(1)
