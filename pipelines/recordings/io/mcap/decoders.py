"""Message decoders for the three encodings the MCAP reader understands.

``json``
    :class:`JsonDecoderFactory` (shipped here: the ``mcap`` package has none); messages decode
    to plain ``dict``/``list`` with :func:`json.loads`.
``protobuf``
    ``mcap_protobuf.decoder.DecoderFactory`` (message classes built from the schema's
    ``FileDescriptorSet``).
``cdr`` (ROS 2)
    ``mcap_ros2.decoder.DecoderFactory`` (``ros2msg`` schemas, e.g. ``sensor_msgs/msg/JointState``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from mcap.decoder import DecoderFactory
from mcap.records import Schema

Decoder = Callable[[bytes], Any]


class JsonDecoderFactory(DecoderFactory):
    """Decoder factory for ``message_encoding == "json"`` (any schema, or none).

    Usable with ``mcap.reader.make_reader(..., decoder_factories=[JsonDecoderFactory()])``.
    """

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Decoder | None:
        if message_encoding != "json":
            return None
        return json.loads


def default_factories() -> list[DecoderFactory]:
    """JSON, protobuf and ROS 2 decoder factories (new instances: they cache per schema id)."""
    from mcap_protobuf.decoder import DecoderFactory as ProtobufFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    return [JsonDecoderFactory(), ProtobufFactory(), Ros2Factory()]


def decoder_for(factories: list[DecoderFactory], message_encoding: str,
                schema: Schema | None) -> Decoder | None:
    """The first decoder a factory offers for this channel, or None."""
    for factory in factories:
        dec = factory.decoder_for(message_encoding, schema)
        if dec is not None:
            return dec
    return None
