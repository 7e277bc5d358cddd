"""ROS bags of ``sensor_msgs/JointState``: read into a :class:`~modular_pkm.io.recording.JointStates`
stream, and written (a simulated run, for tests and demonstrations), with the ``rosbags`` library
(pure Python: no ROS installation).

Three storage formats, read alike: ROS 2 bags (a folder with ``metadata.yaml`` and a sqlite3
``.db3`` or an ``.mcap`` file) and ROS 1 bags (one ``.bag`` file). A message's time is its
``header.stamp`` (the driver's clock, when the positions were read); a stream whose stamps are all
zero (a driver that leaves the header empty) is timed by when the bag recorded each message.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

from modular_pkm.io.recording import JointStates
from modular_pkm.support.errors import MeasurementError, OutputError, UserError
from modular_pkm.support.paths import StrPath
from modular_pkm.support.progress import progress

JOINT_STATE = {"ros2": "sensor_msgs/msg/JointState", "ros1": "sensor_msgs/msg/JointState"}
DEFAULT_TOPIC = "/joint_states"
#: Reading more messages than this shows progress (about 10 s of reading; 8 minutes at 100 Hz).
PROGRESS_FROM = 50_000
#: The formats :func:`write_joint_states` writes (``ros1``: a ROS 1 ``.bag`` file).
STORAGES = ("sqlite3", "mcap", "ros1")


def _typestore(ros1: bool) -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UserError("reading or writing ROS bags needs the rosbags library: "
                        "pip install 'modular-pkm[lab]' (or pip install rosbags)") from None

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def read_joint_states(path: StrPath, topic: str = DEFAULT_TOPIC) -> JointStates:
    """The JointState messages of ``topic`` in the bag at ``path`` (a ROS 2 bag folder, or a
    ROS 1 ``.bag`` file), in recorded order, as a stream of times and positions.

    MeasurementError (``PATH: problem``) for a path that is no bag, a bag without ``topic``
    (naming the JointState topics it has), a topic of another type, no messages, or a
    message whose names and positions differ in number.
    """
    store = _typestore(ros1=False)
    from rosbags.highlevel import AnyReader

    path = Path(path)
    src = f"{path} ({topic})"
    if not path.exists():
        raise MeasurementError.at(path, "no such file or folder")
    try:
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except Exception as exc:          # rosbags raises its own errors, and OSError, per format
        raise MeasurementError.at(path, f"not a ROS 1 or ROS 2 bag ({' '.join(str(exc).split())})") from None
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            js = sorted({c.topic for c in reader.connections if c.msgtype.endswith("/JointState")})
            others = sorted({c.topic for c in reader.connections} - set(js))
            have = (f"its JointState topics: {', '.join(js)}" if js else "it has no JointState topic") + (
                f"; other topics: {', '.join(others)}" if others else "")
            raise MeasurementError.at(path, f"no topic {topic} ({have}; --topic chooses)")
        wrong = sorted({c.msgtype for c in conns if not c.msgtype.endswith("/JointState")})
        if wrong:
            raise MeasurementError.at(src, f"messages of type {', '.join(wrong)}, not sensor_msgs/JointState")
        columns: dict[str, int] = {}
        rows: list[dict[int, float]] = []
        stamps: list[float] = []
        recorded: list[float] = []
        total = sum(c.msgcount for c in conns)
        with progress(total, f"messages of {topic}", unit="msg", enabled=total > PROGRESS_FROM) as bar:
            for k, (conn, timestamp, raw) in enumerate(reader.messages(connections=conns)):
                if k % 1000 == 999:
                    bar.update(1000)
                msg: Any = reader.deserialize(raw, conn.msgtype)
                names, pos = list(msg.name), np.asarray(msg.position, dtype=np.float64).ravel()
                if len(names) != pos.size:
                    raise MeasurementError.at(src, f"message {k + 1}: {len(names)} joint names but {pos.size} positions")
                rows.append({columns.setdefault(str(n), len(columns)): float(v) for n, v in zip(names, pos)})
                stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                recorded.append(1e-9 * timestamp)
            bar.update(len(rows) % 1000)
    finally:
        reader.close()
    if not rows:
        raise MeasurementError.at(src, "no messages")
    X = np.full((len(rows), len(columns)), np.nan)
    for i, row in enumerate(rows):
        X[i, list(row)] = list(row.values())
    times = np.asarray(stamps if any(stamps) else recorded)
    return JointStates(times=times, names=tuple(columns), positions=X, source=src)


def write_joint_states(path: StrPath, times: npt.ArrayLike, names: Sequence[str], positions: npt.ArrayLike,
                       storage: str = "mcap", topic: str = DEFAULT_TOPIC,
                       recorded: Optional[npt.ArrayLike] = None) -> Path:
    """Write a JointState message per row of ``positions`` (k, N) stamped ``times`` (k,) s and
    recorded at ``recorded`` (k,) s (default: ``times``) as a bag: ``storage`` ``sqlite3`` or
    ``mcap`` (a ROS 2 bag folder at ``path``) or ``ros1`` (a ``.bag`` file). The path must not
    exist (OutputError).

    >>> t, q = np.arange(3) * 0.01, np.zeros((3, 2))
    >>> bag = write_joint_states(tmp / "run", t, ["j1", "j2"], q, storage="mcap")
    >>> read_joint_states(bag).positions.shape
    (3, 2)
    """
    path = Path(path)
    if storage not in STORAGES:
        raise ValueError(f"storage {storage!r}: choose from {', '.join(STORAGES)}")
    if path.exists():
        raise OutputError.at(path, "exists; a bag is never replaced")
    t = np.asarray(times, dtype=float)
    X = np.asarray(positions, dtype=float)
    ros1 = storage == "ros1"
    store = _typestore(ros1)
    msgtype = JOINT_STATE["ros1" if ros1 else "ros2"]
    JointState = store.types[msgtype]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    names = [str(n) for n in names]
    ns = np.round(t * 1e9).astype(np.int64)
    rec = ns if recorded is None else np.round(np.asarray(recorded, dtype=float) * 1e9).astype(np.int64)
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=8, storage_plugin=plugin)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    with writer:
        conn = writer.add_connection(topic, msgtype, typestore=store)
        empty = np.zeros(0)
        for k in range(len(t)):
            stamp = Time(sec=int(ns[k] // 1_000_000_000), nanosec=int(ns[k] % 1_000_000_000))
            header = Header(seq=k, stamp=stamp, frame_id="") if ros1 else Header(stamp=stamp, frame_id="")
            msg = JointState(header=header, name=names, position=X[k].copy(), velocity=empty, effort=empty)
            writer.write(conn, int(rec[k]), serialize(msg, msgtype))
    return path
