"""The hand-written wire layer of the readers: bytes -> records, definitions and arrays.

These decoders replace per-message decoding with the field's libraries (mcap, mcap-ros2-support,
rosbags) where that was measured to be too slow; each is tested against those libraries as the
reference. They know files, records, channels and message definitions, nothing of Recordings
or streams: the format modules (:mod:`wrenchid.logs.mcap`, :mod:`wrenchid.logs.rosbag`) give
them a :class:`~wrenchid.logs.wire.sink.MessageSink` per channel and build the Recording.

* :mod:`~wrenchid.logs.wire.msgdef`: ``.msg`` definition texts -> :class:`MsgRegistry`.
* :mod:`~wrenchid.logs.wire.selectors`: which fields to extract, checked against a definition.
* :mod:`~wrenchid.logs.wire.layout`, :mod:`~wrenchid.logs.wire.cdr`: CDR and ROS 1 payloads ->
  columns (:class:`BulkDecoder`) or dicts (:class:`MessageDecoder`).
* :mod:`~wrenchid.logs.wire.mcap_records`, :mod:`~wrenchid.logs.wire.mcap_chunks`,
  :mod:`~wrenchid.logs.wire.mcap_messages`, :mod:`~wrenchid.logs.wire.mcap`: MCAP records and
  the summary, chunk decompression ahead of the decoding, message location, the reader.
* :mod:`~wrenchid.logs.wire.rosbag1`: ROS 1 bag records, index and connections.
* :mod:`~wrenchid.logs.wire.dataflash`: ArduPilot DataFlash records (compiled walk with
  resynchronisation on the magic bytes), grouped by message type.
"""
