"""Print a rosbag2 directory's ``metadata.yaml`` in the layout of ``ros2 bag info`` (no ROS installation needed).

This is not ``ros2 bag info``: it reads only ``metadata.yaml`` (what ``ros2 bag info`` summarises) and prints the
same fields: files, size, storage, duration, start and end (ROS time: tracksim's bags start at simulated t = 0,
i.e. 1970-01-01), message count and, per topic, its type, count and serialization format.

Usage: ``python tools/bag_info.py BAG_DIR``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ruamel.yaml import YAML


def _size(n_bytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n_bytes < 1024 or unit == "GiB":
            return f"{n_bytes:.1f} {unit}"
        n_bytes /= 1024
    return ""


def _when(ns: int) -> str:
    seconds, rest = divmod(ns, 1_000_000_000)
    return f"{time.strftime('%b %e %Y %H:%M:%S', time.gmtime(seconds))}.{rest:09d} ({seconds}.{rest:09d})"


def info(bag: Path) -> str:
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    files = meta["relative_file_paths"]
    start = int(meta["starting_time"]["nanoseconds_since_epoch"])
    duration = int(meta["duration"]["nanoseconds"])
    pad = " " * 19
    lines = [f"Files:             {files[0]}", *(pad + f for f in files[1:]),
             f"Bag size:          {_size(sum((bag / f).stat().st_size for f in files))}",
             f"Storage id:        {meta['storage_identifier']}",
             f"ROS Distro:        {meta.get('ros_distro', '')}",
             f"Duration:          {duration // 1_000_000_000}.{duration % 1_000_000_000:09d}s",
             f"Start:             {_when(start)}",
             f"End:               {_when(start + duration)}",
             f"Messages:          {meta['message_count']}"]
    topics = meta["topics_with_message_count"]
    for i, entry in enumerate(topics):
        topic = entry["topic_metadata"]
        head = "Topic information: " if i == 0 else pad
        lines.append(f"{head}Topic: {topic['name']} | Type: {topic['type']} | Count: {entry['message_count']} | "
                     f"Serialization Format: {topic['serialization_format']}")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    print(info(Path(sys.argv[1])))
