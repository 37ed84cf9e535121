"""The environment a ROS process of the platoon starts with: what rcl, rmw and Fast DDS read from it, checked.

A bad value there does not stop a process cleanly. rclpy.init raises for a ROS_DOMAIN_ID that is no number or
above 232 and for a log directory it cannot make (HOME unset, in a systemd unit or under ``env -i``); the node's
constructor raises for a ROS_STATIC_PEERS entry rmw cannot resolve; importing rclpy ends the process with 102 for
another RMW_IMPLEMENTATION; and rcl or Fast DDS go on without a word of consequence where a value is malformed (a
domain of -1 is domain 0, an unknown discovery range is LOCALHOST, a profiles file that does not parse is
ignored, and with it the platoon's heartbeat and lease). :func:`ros_environment` refuses each of these with a
ParameterError naming the variable, and supplies a log directory where the environment gives rcl none.

Nothing here imports rclpy, so the scripts check before it loads (:func:`exit_unless_rmw_loads`, :func:`exit_unless_usable`);
every node and tool applies :func:`ros_environment` as it starts ROS (``platoon_nodes.process.init_ros``), and the
launcher before it starts any process (``platoon_nodes.launch``).
"""

from __future__ import annotations

import os
import pwd
import socket
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping

from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import domain_id_from_environment
from platoon_core.graph.authentication import KEY_FILE_VARIABLE, RunKey, RunKeyError, read_key
from platoon_nodes.middleware import PROFILES_VARIABLE

#: The rmw the platoon runs on: the only one of the ros wheels, and the one its Fast DDS profiles and discovery server are for.
RMW = "rmw_fastrtps_cpp"
#: The values rcl takes for ROS_AUTOMATIC_DISCOVERY_RANGE (unset or empty is LOCALHOST).
DISCOVERY_RANGES = ("OFF", "LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")
DISCOVERY_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
STATIC_PEERS = "ROS_STATIC_PEERS"
#: rcl skips a static peer longer than this (RMW_DISCOVERY_OPTIONS_STATIC_PEERS_MAX_LENGTH - 1), and rmw then fails on the gap.
MAX_PEER_LENGTH = 255
#: The root elements Fast DDS reads a profiles file from; under any other it ignores the whole file.
PROFILES_ROOTS = ("dds", "profiles", "log", "types", "library_settings")
LOG_DIR = "ROS_LOG_DIR"
#: Every variable a ParameterError of this module (or ROS_DOMAIN_ID's rule) may name.
#: The environment variable that asks for full nodes (:mod:`platoon_nodes.lean`), and how it may be spelt.
FULL_NODES = "PLATOON_FULL_NODES"
FULL_NODES_ON = ("1", "true", "yes", "on")
FULL_NODES_OFF = ("", "0", "false", "no", "off")
VARIABLES = frozenset(
    {
        "RMW_IMPLEMENTATION",
        "ROS_DOMAIN_ID",
        DISCOVERY_RANGE,
        STATIC_PEERS,
        PROFILES_VARIABLE,
        LOG_DIR,
        "ROS_HOME",
        FULL_NODES,
        KEY_FILE_VARIABLE,
    }
)


def run_key(environ: Mapping[str, str]) -> RunKey:
    """The run's key, from the file ``PLATOON_RUN_KEY_FILE`` names (the launcher and the launch file set it)."""
    path = environ.get(KEY_FILE_VARIABLE, "")
    if not path:
        raise ParameterError(
            KEY_FILE_VARIABLE,
            "is not set: a node of a run reads the run's key from that file (spawn_platoon.py and the launch file set it)",
        )
    try:
        return read_key(path)
    except RunKeyError as error:
        raise ParameterError(KEY_FILE_VARIABLE, str(error)) from None


def full_nodes(environ: Mapping[str, str]) -> bool:
    """Whether the nodes are to be full (``PLATOON_FULL_NODES``: 1, true, yes or on, in any case), lean if it is unset
    or 0, false, no or off; any other value is refused rather than read as either."""
    value = environ.get(FULL_NODES, "").strip().lower()
    if value not in FULL_NODES_ON + FULL_NODES_OFF:
        spelt = f"{', '.join(FULL_NODES_ON)} (full nodes) or {', '.join(FULL_NODES_OFF[1:])} or unset (lean)"
        raise ParameterError(FULL_NODES, f"must be {spelt}, got {environ[FULL_NODES]!r}")
    return value in FULL_NODES_ON


def describe(error: ParameterError) -> str:
    """A ParameterError about the environment as the tools print it."""
    return f"environment variable {error.name}: {error.reason}"


def check_rmw(environ: Mapping[str, str]) -> None:
    """RMW_IMPLEMENTATION unset, empty or :data:`RMW`: with any other, loading rcl ends the process (exit 102)."""
    value = environ.get("RMW_IMPLEMENTATION", "")
    if value not in ("", RMW):
        raise ParameterError("RMW_IMPLEMENTATION", f"must be {RMW} (the rmw of the ros wheels) or unset, got {value!r}")


def discovery_range(environ: Mapping[str, str]) -> str:
    """The discovery range rcl takes from ``environ``: one of :data:`DISCOVERY_RANGES`, LOCALHOST if unset or empty.

    rcl reads any other value as LOCALHOST with a warning from every process; a typo of SUBNET would keep a
    platoon of several hosts on one.
    """
    value = environ.get(DISCOVERY_RANGE, "") or "LOCALHOST"
    if value not in DISCOVERY_RANGES:
        raise ParameterError(DISCOVERY_RANGE, f"must be one of {', '.join(DISCOVERY_RANGES)} (or unset: LOCALHOST), got {value!r}")
    return value


def check_static_peers(environ: Mapping[str, str]) -> None:
    """Every ROS_STATIC_PEERS entry (``;``-separated) an address or a host name this machine resolves, as rmw needs.

    rmw_fastrtps resolves each entry when a node is made, and an entry it cannot resolve (or one rcl skipped as
    too long) makes the node's constructor raise. With discovery OFF rcl ignores the variable, and so does this.
    """
    if discovery_range(environ) == "OFF":
        return
    for peer in environ.get(STATIC_PEERS, "").split(";"):
        if not peer:
            continue  # rcl skips empty entries
        if len(peer) > MAX_PEER_LENGTH:
            raise ParameterError(STATIC_PEERS, f"an entry may have at most {MAX_PEER_LENGTH} characters, got one of {len(peer)}")
        try:
            socket.getaddrinfo(peer, None)
        except (OSError, UnicodeError) as error:
            reason = f"{peer!r} is neither an IP address nor a host name this machine resolves ({error}); separate entries with ';'"
            raise ParameterError(STATIC_PEERS, reason) from error


def check_profiles(environ: Mapping[str, str]) -> None:
    """A FASTDDS_DEFAULT_PROFILES_FILE the environment names is a readable XML file of Fast DDS profiles.

    Fast DDS logs an error for a file it cannot read or parse and then runs every participant with its defaults:
    none of the file's settings, nor the platoon's 50 ms heartbeat and 6 s lease (middleware.profiles_file). That
    run would be slow to repair lost samples and slow to notice a crashed process, and nothing else would say
    why; so this refuses it rather than warning. Whether each element is one Fast DDS knows is its own check.
    """
    if PROFILES_VARIABLE not in environ:
        return
    name = environ[PROFILES_VARIABLE]
    if not name:
        raise ParameterError(PROFILES_VARIABLE, "is empty; name a Fast DDS XML profiles file, or unset it to use the platoon's")
    try:
        root = ET.parse(name).getroot()
    except ET.ParseError as error:
        raise ParameterError(
            PROFILES_VARIABLE, f"{name} is not well-formed XML ({error}); Fast DDS would ignore the whole file and run with its defaults"
        ) from error
    except OSError as error:
        raise ParameterError(PROFILES_VARIABLE, f"cannot read {name} ({error.strerror or error})") from error
    tag = root.tag.rpartition("}")[2]  # Fast DDS matches the element's name, whatever its XML namespace
    if tag not in PROFILES_ROOTS:
        roots = ", ".join(f"<{root}>" for root in PROFILES_ROOTS)
        raise ParameterError(PROFILES_VARIABLE, f"{name} has the root element <{tag}>; Fast DDS reads only {roots} and would ignore it")


def _unusable(directory: str, own: bool = False) -> str | None:
    """Why rcl could not write its logs into ``directory`` (made here if missing, as rcl makes it), or None.

    ``own``: it must also belong to this user (a directory of a shared temporary directory someone else may have made).
    """
    try:
        os.makedirs(directory, exist_ok=True)
        if own and os.stat(directory).st_uid != os.getuid():
            return "it belongs to another user"
    except OSError as error:
        return error.strerror or str(error)
    if not os.access(directory, os.W_OK | os.X_OK):
        return "it is not writable"
    return None


def _account_home() -> str | None:
    """This user's home directory in the password database (where Python's expanduser looks without HOME)."""
    try:
        return pwd.getpwuid(os.getuid()).pw_dir or None
    except KeyError:
        return None


def log_directory(environ: Mapping[str, str]) -> dict[str, str]:
    """What ``environ`` needs so that rcl's logging starts: ``{ROS_LOG_DIR: ...}`` where rcl's own choice fails, else nothing.

    rcl logs to ROS_LOG_DIR, else ROS_HOME/log, else ~/.ros/log, expanding a leading ~ with HOME; rclpy.init
    raises where HOME is unset or empty, or the directory cannot be made. A directory the environment names
    (ROS_LOG_DIR, ROS_HOME) that cannot be used is a ParameterError naming it. With neither, the logs go, as
    Python's expanduser would put them, under the home directory of the password database, else into a
    directory of this user's in the temporary directory.
    """
    if environ.get(LOG_DIR):
        source, chosen = LOG_DIR, environ[LOG_DIR]
    elif environ.get("ROS_HOME"):
        source, chosen = "ROS_HOME", os.path.join(environ["ROS_HOME"], "log")
    else:
        source, chosen = "HOME", os.path.join("~", ".ros", "log")
    home = environ.get("HOME", "")
    tried: list[str] = []
    if not chosen.startswith("~"):
        expanded: str | None = chosen
    else:
        expanded = home + chosen[1:] if home else None  # as rcutils_expand_user: ~ is HOME, whatever follows
    if expanded is not None:
        if (problem := _unusable(expanded)) is None:
            return {}
        if source != "HOME":
            reason = f"gives the ROS log directory {expanded}, which cannot be used ({problem}); give a writable directory"
            raise ParameterError(source, reason)
        tried.append(f"{expanded} ({problem})")
    else:
        tried.append(f"{chosen} (HOME is {'empty' if 'HOME' in environ else 'unset'})")
    fallbacks = []
    if chosen.startswith("~") and (account := _account_home()) is not None:
        fallbacks.append((account + chosen[1:], False))
    if source == "HOME":
        fallbacks.append((os.path.join(tempfile.gettempdir(), f"ros_log_{os.getuid()}"), True))
    for candidate, own in fallbacks:
        if (problem := _unusable(candidate, own)) is None:
            return {LOG_DIR: candidate}
        tried.append(f"{candidate} ({problem})")
    reason = f"no usable ROS log directory: {', '.join(tried)}; set {LOG_DIR} to a writable directory"
    raise ParameterError(source if source != "HOME" else LOG_DIR, reason)


def ros_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """``environ``, checked as a ROS process of the platoon reads it, with a log directory added where it needs one.

    Raises a ParameterError naming the first variable that would stop the process or change what it does
    unasked. RMW_IMPLEMENTATION is :func:`check_rmw`'s: by the time a node runs, rclpy has loaded.
    """
    domain_id_from_environment(environ)
    full_nodes(environ)
    check_static_peers(environ)  # checks the discovery range too
    check_profiles(environ)
    return {**environ, **log_directory(environ)}


def exit_unless_rmw_loads(program: str) -> None:
    """Before rclpy loads: exit 2 naming RMW_IMPLEMENTATION if rcl would end the process for it (with 102, at its import)."""
    try:
        check_rmw(os.environ)
    except ParameterError as error:
        print(f"{program}: error: {describe(error)}", file=sys.stderr)
        sys.exit(2)


def exit_unless_usable(program: str) -> None:
    """Before rclpy loads: this process's environment checked and completed (os.environ), or exit 2 naming the variable."""
    exit_unless_rmw_loads(program)
    try:
        completed = ros_environment(os.environ)
    except ParameterError as error:
        print(f"{program}: error: {describe(error)}", file=sys.stderr)
        sys.exit(2)
    os.environ.update(completed)
