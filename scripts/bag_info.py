#!/usr/bin/env python3
"""What a recorded run holds, like `ros2 bag info`, plus the platoon's config and how the run ended.

    python scripts/bag_info.py runs/RUN [--json] [-t | -v] [--sort name|type|count]
    python scripts/bag_info.py runs/RUN/RUN_0.mcap              a bare MCAP file, as ros2 bag info takes it

Counts come from reading the MCAP file itself, so a bag whose writer died
(metadata still "recording", no MCAP summary) is described as far as it can be read, and
so is a bag still being recorded (its directory held by the recording process), which it says.
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from platoon_core.bag.file import (  # noqa: E402
    CDR_ERRORS,
    BagContents,
    BagError,
    bag_file,
    embedded_metadata,
    offered_profiles,
    read_metadata,
    recorded_topics,
)
from platoon_core.bag.writer import typestore  # noqa: E402
from platoon_core.common.run_rules import file_size  # noqa: E402
from platoon_core.graph.contract import CONFIG_TYPE, REJECTED_TYPE  # noqa: E402


def describe(path: Path) -> dict[str, Any]:
    """Everything the tool prints of the bag directory or bare MCAP file ``path``."""
    if path.is_file():  # a bare MCAP file: its metadata is the copy rosbag2's writer embeds, if it is there
        directory, mcap, metadata = path.parent, path, embedded_metadata(path)
        files = [path]
    else:
        directory, metadata = path, read_metadata(path)
        mcap, files = bag_file(path), sorted(path.glob("*.mcap"))
    contents = BagContents(mcap)
    counts: dict[str, int] = {}
    sizes: dict[str, int] = {}
    first = last = None
    config: dict[str, Any] | None = None
    quarantine: dict[str, int] = {}  # the topic each quarantined message was refused on -> how many
    for topic, msgtype, log_time, data in contents.messages():
        counts[topic] = counts.get(topic, 0) + 1
        sizes[topic] = sizes.get(topic, 0) + len(data)
        first = log_time if first is None else min(first, log_time)
        last = log_time if last is None else max(last, log_time)
        if msgtype == REJECTED_TYPE:
            try:
                refused_on = str(getattr(typestore().deserialize_cdr(data, REJECTED_TYPE), "topic"))  # noqa: B009 - rosbags' dataclass
            except CDR_ERRORS:
                refused_on = "?"
            quarantine[refused_on] = quarantine.get(refused_on, 0) + 1
        if config is None and msgtype == CONFIG_TYPE:
            try:
                message: Any = typestore().deserialize_cdr(data, CONFIG_TYPE)
            except CDR_ERRORS:
                config = {"undecodable": True}
                continue
            config = {k: _plain(getattr(message, k)) for k in message.__dataclass_fields__ if k not in ("header", "__msgtype__")}
    qos = {topic.get("name"): _qos(offered_profiles(topic)) for topic in recorded_topics(metadata)}
    qos.update({t: _qos(offered_profiles({"offered_qos_profiles": text})) for t, text in contents.channel_qos.items() if t not in qos})
    custom = metadata.get("custom_data") or {}
    # ros2 bag info lists every topic of the bag, those without a message too (Count: 0)
    declared = {t["name"]: str(t.get("type") or "") for t in recorded_topics(metadata) if isinstance(t.get("name"), str)}
    declared |= contents.types
    for name in declared.keys() - counts.keys():
        counts[name], sizes[name] = 0, 0
        contents.types.setdefault(name, declared[name])
    topics = [
        {"name": t, "type": contents.types[t], "count": n, "size_bytes": sizes[t], "qos": qos.get(t, "")} for t, n in sorted(counts.items())
    ]
    return {
        "path": str(path),
        "files": [p.name for p in files],
        "size_bytes": sum(p.stat().st_size for p in files)
        if path.is_file()
        else sum(p.stat().st_size for p in directory.iterdir() if p.is_file()),
        "storage_identifier": metadata.get("storage_identifier", "mcap"),
        "ros_distro": metadata.get("ros_distro") or "unknown",
        "start_ns": first,
        "end_ns": last,
        "duration_ns": (last - first) if first is not None and last is not None else 0,
        "message_count": sum(counts.values()),
        "topics": topics,
        "status": custom.get("status", "unknown"),
        "being_recorded": contents.recording,
        "message": custom.get("message", ""),
        "truncated": contents.truncated,
        "partial": contents.damage(),
        "config": config,
        "quarantine": quarantine,
        "quarantined": int(custom.get("quarantined_messages", sum(quarantine.values()))),
    }


#: What a bag that says "recording" is, by whether a process still holds its directory (None: the file system cannot tell).
RECORDER_STATES = {
    True: "still being recorded: a process holds the run directory",
    False: "the recorder stopped without closing the bag: it was killed or crashed",
    None: "not closed: still being recorded, or its recorder was killed or crashed (this file system keeps no locks to tell)",
}


def _plain(value: Any) -> Any:
    """A config field as JSON has it: arrays as lists, builtin_interfaces/Time as nanoseconds."""
    if hasattr(value, "nanosec"):
        return int(value.sec) * 1_000_000_000 + int(value.nanosec)
    return value.tolist() if hasattr(value, "tolist") else value


def _qos(profiles: list[dict[str, Any]]) -> str:
    if not profiles:
        return ""
    profile = profiles[0]
    return (
        f"{profile.get('reliability', '?')}, {profile.get('durability', '?')}, {profile.get('history', '?')}({profile.get('depth', '?')})"
    )


def _time(ns: int | None) -> str:
    """A time as ros2 bag info prints it: local time, the day of the month space-padded (``%b %e %Y``)."""
    if ns is None:
        return "-"
    seconds, nanoseconds = divmod(ns, 1_000_000_000)
    stamp = datetime.fromtimestamp(seconds)
    return f"{stamp:%b %e %Y %H:%M:%S}.{nanoseconds:09d} ({seconds}.{nanoseconds:09d})"


#: The orders of ``--sort``, as ros2 bag info's (rosbag2_py's sorting methods).
SORT_KEYS = {"name": lambda t: t["name"], "type": lambda t: (t["type"], t["name"]), "count": lambda t: (t["count"], t["name"])}


def render(info: dict[str, Any], verbose: bool = False, sort: str = "name") -> str:
    width = max((len(t["name"]) for t in info["topics"]), default=10)
    topics = sorted(info["topics"], key=SORT_KEYS[sort])
    size = (lambda t: f"Size Contribution: {file_size(t['size_bytes'])} | ") if verbose else (lambda t: "")
    lines = [
        f"Files:             {', '.join(info['files'])}",
        f"Bag size:          {file_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}",
        f"ROS Distro:        {info['ros_distro']}",
        f"Duration:          {info['duration_ns'] / 1e9:.9f}s",
        f"Start:             {_time(info['start_ns'])}",
        f"End:               {_time(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
        "Topic information: "
        + "\n                   ".join(
            f"Topic: {t['name']:<{width}} | Type: {t['type']} | Count: {t['count']} | {size(t)}Serialization Format: cdr | QoS: {t['qos']}"
            for t in topics
        ),
        f"Run ended:         {info['status']}: {info['message']}",
    ]
    if info["quarantined"] or info["quarantine"]:
        kept = sum(info["quarantine"].values())
        where = ", ".join(f"{n} on {topic}" for topic, n in sorted(info["quarantine"].items(), key=lambda item: -item[1]))
        beyond = f" ({info['quarantined'] - kept} more counted, not kept)" if info["quarantined"] > kept else ""
        lines.append(f"Quarantine:        {info['quarantined']} messages in the quarantine, refused by the recorder: {where}{beyond}")
    if info["status"] == "recording":
        lines.append(f"                   ({RECORDER_STATES[info['being_recorded']]})")
    if info["partial"]:
        lines.append(f"Partial:           {info['partial']}; what follows is what it holds")
    c = info["config"]
    if c and c.get("undecodable"):
        lines.append(f"Platoon:           a {CONFIG_TYPE} channel whose message cannot be decoded")
    elif c:
        lines += [
            f"Platoon:           N = {c['num_vehicles']}, hp = {c['hp']:g}, hd = {c['hd']:g}, mode {c['mode']}, "
            f"dt = {c['dt']:g} s, {c['num_steps']} steps ({c['duration']:g} s)",
            f"                   law {c.get('law') or 'bidirectional'} on {c.get('dynamics') or 'double-integrator'}"
            + (f", topology {c['topology']}" if c.get("topology") else ""),
            f"                   leader {c['leader']}, disturbance {c['disturbance']}, seed {c['seed']}, run ID {c['run_id']}",
            *([f"                   manoeuvres {c['manoeuvres']}"] if c.get("manoeuvres") else []),
            f"                   {c['software_version']}",
        ]
    elif info["being_recorded"]:
        lines.append(f"Platoon:           no {CONFIG_TYPE} message written yet (the recorder writes whole chunks)")
    else:
        lines.append(f"Platoon:           no {CONFIG_TYPE} message: not a platoon run")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bag_info.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", metavar="BAG", help="a run directory, or a bare .mcap file")
    parser.add_argument("--json", action="store_true", help="print the description as JSON")
    parser.add_argument("-t", "--topic-name", action="store_true", help="only the names of the topics, one a line")
    parser.add_argument("-v", "--verbose", action="store_true", help="each topic's size contribution too")
    parser.add_argument("--sort", choices=tuple(SORT_KEYS), default="name", help="the order of the topics (default name)")
    parser.add_argument("--partial", action="store_true", help="exit 0 for a damaged or cut bag too (else 3)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.topic_name and args.verbose:  # as ros2 bag info warns of it
        print("bag_info.py: warning: both -t and -v are given; -t is ignored", file=sys.stderr)
        args.topic_name = False
    path = Path(args.bag)
    if not path.exists():
        print(f"bag_info.py: error: {path}: no such bag directory or .mcap file", file=sys.stderr)
        return 2
    try:
        info = describe(path)
    except BagError as error:
        print(f"bag_info.py: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2))
    elif args.topic_name:
        print("\n".join(t["name"] for t in sorted(info["topics"], key=SORT_KEYS[args.sort])))
    else:
        print(render(info, args.verbose, args.sort))
    return 3 if info["partial"] and not args.partial else 0


if __name__ == "__main__":
    exit_with(main)
