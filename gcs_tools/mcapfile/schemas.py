"""Protobuf message types made at run time from a table of fields, with the schema an MCAP channel carries.

Why: the telemetry topics (docs/telemetry.md) and MAVLink messages have no Foxglove schema; a protobuf
message per topic keeps every field by name and type, and any MCAP reader decodes it from the schema stored
in the file (a serialized google.protobuf.FileDescriptorSet, Foxglove's protobuf convention), as Foxglove,
PlotJuggler and Rerun do. Field kinds: "double", "repeated" (of double), "string", "int64".
"""
from __future__ import annotations

from dataclasses import dataclass

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

_TYPES = {
    "double": (descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE, descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL),
    "repeated": (descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE, descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED),
    "string": (descriptor_pb2.FieldDescriptorProto.TYPE_STRING, descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL),
    "int64": (descriptor_pb2.FieldDescriptorProto.TYPE_INT64, descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL),
}


@dataclass(frozen=True)
class MessageType:
    """A protobuf message type: `full_name` (e.g. rov.telemetry.Truth), its class, and the schema bytes."""
    full_name: str
    cls: type
    schema: bytes            # serialized FileDescriptorSet holding the one file that defines it

    def encode(self, **values) -> bytes:
        return self.cls(**values).SerializeToString()


def message_type(package: str, name: str, fields: list[tuple[str, str]]) -> MessageType:
    """Message `package.name` with `fields` [(field name, kind)], numbered in order from 1."""
    file = descriptor_pb2.FileDescriptorProto(name=f"{package.replace('.', '/')}/{name}.proto", package=package,
                                              syntax="proto3")
    message = file.message_type.add(name=name)
    for number, (field, kind) in enumerate(fields, start=1):
        type_, label = _TYPES[kind]
        message.field.add(name=field, number=number, type=type_, label=label)
    pool = descriptor_pool.DescriptorPool()      # one pool per type: names never clash between files
    pool.Add(file)
    descriptor = pool.FindMessageTypeByName(f"{package}.{name}")
    schema = descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()
    return MessageType(f"{package}.{name}", message_factory.GetMessageClass(descriptor), schema)


def camel(topic: str) -> str:
    """'sensors/imu' -> 'SensorsImu', 'control/z' -> 'ControlZ'."""
    return "".join(part.capitalize() for part in topic.replace("/", "_").split("_"))
