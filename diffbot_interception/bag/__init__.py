"""rosbag2-compatible MCAP bags: write, read, repair (pure: no rclpy Node).

:mod:`.msgdefs` builds schema text from the installed ``.msg`` files,
:mod:`.writer` writes bag directories as rosbag2 Jazzy's MCAP storage does (split
by size or duration; one :mod:`.mcapfile` per file; :mod:`.metadata` for
``metadata.yaml``), :mod:`.reader` reads ours, rosbag2's and bare ``.mcap`` files
(also ones cut short, with :mod:`.scan`), :mod:`.repair` rebuilds a finished bag
after a crash or a full disk (import it from there; it also runs as
``python -m diffbot_interception.bag.repair``), :mod:`.qos` converts QoS profiles,
:mod:`.recording` does a live recorder's bookkeeping (with :mod:`.sequences` for
missed messages and :mod:`.space` for disk space).
"""
from diffbot_interception.bag.reader import (  # noqa: F401
                     BagError,
                     RawMessage,
                     TopicInfo,
                     iter_raw,
                     read_metadata,
                     topic_counts,
                     topic_info,
)
from diffbot_interception.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter  # noqa: F401
