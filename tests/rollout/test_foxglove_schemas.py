"""The rollout log's hand-written Foxglove JSON schemas, field by field against the official
definitions the Foxglove SDK ships (``foxglove-sdk``: ``foxglove.messages.<Name>.get_schema()``,
a protobuf FileDescriptorSet - the SDK has no JSON schemas), and the messages we write against
our schemas. Together: every field written is a field of the official message, of its type."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hexapod_gym.rollout import foxglove as ours

fox = pytest.importorskip("foxglove.messages")
descriptor_pb2 = pytest.importorskip("google.protobuf.descriptor_pb2")
F = descriptor_pb2.FieldDescriptorProto

#: protobuf scalar types -> the JSON Schema type of Foxglove's JSON encoding.
JSON_TYPE = {F.TYPE_DOUBLE: "number", F.TYPE_FLOAT: "number", F.TYPE_BOOL: "boolean",
             F.TYPE_STRING: "string", F.TYPE_ENUM: "integer",
             **{t: "integer" for t in (F.TYPE_INT32, F.TYPE_INT64, F.TYPE_UINT32, F.TYPE_UINT64,
                                       F.TYPE_FIXED32, F.TYPE_FIXED64, F.TYPE_SINT32,
                                       F.TYPE_SINT64, F.TYPE_SFIXED32, F.TYPE_SFIXED64)}}
#: Foxglove's JSON encoding writes protobuf's Timestamp / Duration as {sec, nsec}.
TIME_TYPES = ("google.protobuf.Timestamp", "google.protobuf.Duration")


def _official(name: str) -> tuple[dict[str, Any], Any]:
    """{full message name: DescriptorProto} of the SDK's schema ``name``, and its enums."""
    schema = getattr(fox, name.removeprefix("foxglove.")).get_schema()
    assert schema.name == name and schema.encoding == "protobuf"
    files = descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data)).file
    return {f"{f.package}.{m.name}": m for f in files for m in f.message_type}, files


def _resolve(node: dict, root: dict) -> dict:
    ref = node.get("$ref")
    if ref is None:
        return node
    assert ref.startswith("#/$defs/"), ref
    return root["$defs"][ref.removeprefix("#/$defs/")]


def _check(node: dict, root: dict, message: str, messages: dict, where: str) -> int:
    """Every property of ``node`` is a field of ``message`` with the matching type; returns
    the number of leaf fields checked."""
    node = _resolve(node, root)
    assert node.get("type") == "object", where
    props = node.get("properties", {})
    if message in TIME_TYPES:
        assert props == {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}, where
        return 2
    fields = {f.name: f for f in messages[message].field}
    n = 0
    for name, sub in props.items():
        at = f"{where}.{name}"
        assert name in fields, f"{at}: not a field of {message} ({sorted(fields)})"
        f, sub = fields[name], _resolve(sub, root)
        if f.label == F.LABEL_REPEATED:
            assert sub.get("type") == "array", at
            sub = sub.get("items")
            if sub is None:  # an array we write empty (SceneUpdate.deletions)
                continue
        if f.type == F.TYPE_MESSAGE:
            n += _check(sub, root, f.type_name.lstrip("."), messages, at)
        else:
            assert _resolve(sub, root).get("type") == JSON_TYPE[f.type], f"{at}: {f.type}"
            n += 1
    return n


@pytest.mark.parametrize("name", sorted(ours.SCHEMAS))
def test_our_schema_is_a_subset_of_the_official_one(name):
    schema = ours.SCHEMAS[name]
    assert schema["title"] == name
    messages, _ = _official(name)
    assert _check(schema, schema, name, messages, name) >= 5


def test_log_levels_are_foxglove_s():
    messages, _ = _official("foxglove.Log")
    (level,) = [e for e in messages["foxglove.Log"].enum_type if e.name == "Level"]
    assert ours.LOG_LEVELS == {v.name.lower(): v.number for v in level.value if v.number}


def _written(msg: Any, node: dict, root: dict, where: str) -> None:
    """Every key of the message ``msg`` is declared in our schema ``node``, with its type."""
    node = _resolve(node, root)
    if isinstance(msg, dict):
        props = node["properties"]
        for k, v in msg.items():
            assert k in props, f"{where}.{k}: written but not in the schema"
            _written(v, props[k], root, f"{where}.{k}")
    elif isinstance(msg, list):
        for i, v in enumerate(msg):
            _written(v, node["items"], root, f"{where}[{i}]")
    else:
        kind = {bool: "boolean", int: "integer", float: "number", str: "string"}[type(msg)]
        assert node["type"] == kind, f"{where}: {kind} against {node['type']}"


def test_the_messages_we_write_are_in_our_schemas():
    q = np.zeros(18)
    for name, msg in [
            ("foxglove.FrameTransforms",
             ours.frame_transforms_message(1.5, np.array([1.0, 0, 0, 0]), 0.1, q)),
            ("foxglove.SceneUpdate", ours.robot_scene_message(0.0)),
            ("foxglove.Log", ours.log_message(2.0, "warning", "tilt"))]:
        schema = ours.SCHEMAS[name]
        _written(msg, schema, schema, name)
