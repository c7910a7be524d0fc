"""ROS bags → famcli datasets (and a small writer for tests and rendered routes).

Reading goes through rosbags' :class:`~rosbags.highlevel.AnyReader`, which opens
ROS 1 ``.bag`` files and ROS 2 bags (a folder with ``metadata.yaml``; sqlite3 or
MCAP storage). Message definitions come from the bag; ROS 2 bags without them
fall back to the ROS 2 Humble typestore.

Images
    ``sensor_msgs/Image`` in every encoding rosbags-image converts to RGB
    (rgb8, bgr8, mono8, rgba8, bayer_*8, yuv422, …). 16-bit encodings (mono16,
    rgb16, bayer_*16, …) are converted in 16 bit and then scaled to 8 bit by
    ``v8 = round(v16 / 257)`` (so 0 → 0, 65535 → 255, 257·k → k).
    ``sensor_msgs/CompressedImage`` is decoded by OpenCV (JPEG, PNG, …); QOI
    (``qoi; rgb8``, as ``qoi_image_transport`` writes it) by the optional
    ``qoi`` package. Anything else is an :class:`InputError` naming the topic
    and the format.

Poses
    ``geometry_msgs/PoseStamped``, ``nav_msgs/Odometry``,
    ``geometry_msgs/TransformStamped`` and ``tf2_msgs/TFMessage`` (one child
    frame chosen by ``child_frame``). Poses are interpolated to each image's
    stamp: position linearly; yaw, pitch and roll from the quaternion (ZYX,
    ``yaw = atan2(2(wz + xy), 1 - 2(y² + z²))``), unwrapped, interpolated
    linearly, and the heading wrapped to [0, 360). Images stamped before the
    first or after the last pose get the nearest pose (clamped); the count is
    reported and their ``pose_gap_s`` column says how far away in time it was.

Time
    A message's stamp is its header stamp; a zero header stamp falls back to
    the bag's receive time. ``t`` is seconds from the first selected image of
    the sequence; ``stamp_ns`` (an extra column) keeps the absolute stamp.
"""

from __future__ import annotations

import contextlib
import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import cv2
import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.infra.paths import file_kind, resolve_inside
from famcli.infra.progress import info, progress
from famcli.camera import size_keeping_aspect, warn_aspect_change
from famcli.infra.provenance import sha256_file, write_run_json

__all__ = [
    "IMAGE_TYPES",
    "POSE_TYPES",
    "TopicSummary",
    "open_bag",
    "list_topics",
    "decode_image_message",
    "quaternion_to_euler_rad",
    "yaw_to_quaternion",
    "read_poses",
    "interpolate_poses",
    "iter_bag_images",
    "extract_bag",
]

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
POSE_TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/TransformStamped",
    "tf2_msgs/msg/TFMessage",
    "tf/msg/tfMessage",  # ROS 1's older /tf type, same layout
)


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: name, message type and message count."""

    topic: str
    msgtype: str
    count: int

    @property
    def is_image(self) -> bool:
        return self.msgtype in IMAGE_TYPES

    @property
    def is_pose(self) -> bool:
        return self.msgtype in POSE_TYPES


def _bag_error(path: os.PathLike | str, exc: BaseException) -> InputError:
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return InputError(f"cannot read {path} as a ROS bag: {detail}")


def _check_bag_folder(folder: Path, follow_symlinks: bool) -> None:
    """The path policy (famcli/infra/paths.py) for the files of a ROS 2 bag folder: metadata.yaml and the
    .db3/.mcap files rosbags reads, and every other file run.json hashes. A link out of the folder is refused
    unless ``follow_symlinks``; a dangling or looping link is named; a FIFO or device is refused, not opened
    (opening a FIFO waits for a writer)."""
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        with contextlib.suppress(OSError):  # a looping link raises here; resolve_inside names it
            if entry.is_dir():  # rosbags and run.json read no sub-folder
                continue
        real = resolve_inside(folder, entry.name, follow_symlinks=follow_symlinks)
        mode = os.stat(real).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(f"{folder / entry.name} is not a regular file ({file_kind(mode)}): refusing to read it")


@contextlib.contextmanager
def open_bag(path: os.PathLike | str, follow_symlinks: bool = False) -> Iterator[Any]:
    """Open one ROS 1 or ROS 2 bag with rosbags' AnyReader (errors become :class:`InputError`).

    Parameters
    ----------
    path : path-like
        A ROS 1 ``.bag`` file, or a ROS 2 bag folder (``metadata.yaml`` inside).
    follow_symlinks : read files of a ROS 2 bag folder that are symbolic links out of it
        (refused otherwise, as every folder famcli reads: docs/terminal.md, "Paths").
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise InputError(f"bag not found: {p}")
    if p.is_file() and p.suffix != ".bag":
        # AnyReader takes any non-.bag path for a ROS 2 folder; say what a bag is instead.
        if p.suffix in (".db3", ".mcap") and (p.parent / "metadata.yaml").is_file():
            p = p.parent
        else:
            raise InputError(f"{p} is not a ROS bag (expected a ROS 1 .bag file or a ROS 2 bag folder)")
    if p.is_dir():
        if not os.path.lexists(p / "metadata.yaml"):
            raise InputError(f"{p} is not a ROS 2 bag: metadata.yaml is missing")
        _check_bag_folder(p, follow_symlinks)
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except InputError:
        raise
    except Exception as exc:  # rosbags raises several types for damaged files
        raise _bag_error(p, exc) from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def list_topics(path: os.PathLike | str, follow_symlinks: bool = False) -> list[TopicSummary]:
    """Topics of a bag with their message types and counts, sorted by topic name (``follow_symlinks``: as
    :func:`open_bag`)."""
    with open_bag(path, follow_symlinks) as reader:
        counts: dict[tuple[str, str], int] = {}
        for c in reader.connections:
            key = (c.topic, c.msgtype)
            counts[key] = counts.get(key, 0) + int(c.msgcount)
    return [TopicSummary(t, m, n) for (t, m), n in sorted(counts.items())]


# -- images --------------------------------------------------------------------------------------------


def _scale16_to_8(img16: np.ndarray) -> np.ndarray:
    return ((img16.astype(np.uint32) + 128) // 257).astype(np.uint8)


def decode_image_message(msg: Any, topic: str = "", msgtype: str | None = None) -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` message to RGB uint8 (h, w, 3).

    Raises :class:`InputError` naming the topic and the encoding/format when it
    cannot be decoded.
    """
    where = f"topic {topic}: " if topic else ""
    if hasattr(msg, "format"):  # CompressedImage
        fmt = str(msg.format)
        data = np.frombuffer(bytes(msg.data), np.uint8)
        bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
        if bgr is not None:
            return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        if "qoi" in fmt.lower():
            try:
                import qoi
            except ImportError:
                raise InputError(
                    f"{where}CompressedImage format {fmt!r} (QOI) cannot be decoded by OpenCV; "
                    "install the 'qoi' package to read it"
                ) from None
            try:
                img = qoi.decode(bytes(msg.data))
            except Exception:
                img = None
            if img is not None and img.ndim == 3 and img.shape[2] in (3, 4):
                return np.ascontiguousarray(img[:, :, :3])
        raise InputError(f"{where}cannot decode CompressedImage format {fmt!r} (OpenCV reads JPEG/PNG; QOI needs the 'qoi' package)")
    from rosbags.image import ImageConversionError, ImageFormatError, image_to_cvimage
    from rosbags.image.image import to_cvtype

    enc = str(msg.encoding)
    if int(msg.width) < 1 or int(msg.height) < 1:
        raise InputError(f"{where}an Image of {int(msg.width)}x{int(msg.height)} pixels has no pixels to extract")
    try:
        depth, _, _, channels = to_cvtype(enc)
        row = int(msg.width) * channels * depth // 8
        if int(msg.step) < row:
            raise InputError(f"{where}Image step (bytes per row) is {int(msg.step)}, less than a row of {msg.width} "
                             f"{enc} pixels ({row} bytes): the message is damaged")
        if len(msg.data) < int(msg.height) * int(msg.step):
            raise InputError(f"{where}Image data is {len(msg.data)} bytes, too short for {msg.width}x{msg.height} {enc}")
        if depth == 16:
            return _scale16_to_8(image_to_cvimage(msg, "rgb16"))
        if depth == 8:
            return np.ascontiguousarray(image_to_cvimage(msg, "rgb8"))
    except (ImageFormatError, ImageConversionError, KeyError, cv2.error, ValueError, TypeError):
        pass
    raise InputError(f"{where}cannot convert Image encoding {enc!r} to RGB")


# -- poses ---------------------------------------------------------------------------------------------


def quaternion_to_euler_rad(qx, qy, qz, qw) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(yaw, pitch, roll) in radians of unit quaternions (ZYX / REP-103; pitch positive nose down).

    ``yaw = atan2(2(wz + xy), 1 - 2(y² + z²))``,
    ``pitch = asin(2(wy - zx))``, ``roll = atan2(2(wx + yz), 1 - 2(x² + y²))``.
    """
    qx, qy, qz, qw = (np.asarray(v, dtype=float) for v in (qx, qy, qz, qw))
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    pitch = np.arcsin(np.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0))
    roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    return yaw, pitch, roll


def yaw_to_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw_rad`` about +z."""
    return 0.0, 0.0, float(np.sin(yaw_rad / 2.0)), float(np.cos(yaw_rad / 2.0))


def _stamp_ns(header: Any, bag_ns: int) -> int:
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns != 0 else int(bag_ns)


def read_poses(reader: Any, topic: str, child_frame: str | None = None) -> dict[str, np.ndarray]:
    """Read a pose topic from an open AnyReader.

    Returns
    -------
    dict
        ``t_ns`` (n,) int64 sorted, ``xyz`` (n, 3) metres, ``yaw_rad``,
        ``pitch_rad``, ``roll_rad`` (n,).

    Raises :class:`InputError` for a missing topic or unsupported type (listing
    the pose topics the bag has), or a missing/ambiguous child frame (listing
    the child frames).
    """
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = sorted({c.topic for c in reader.connections if c.msgtype in POSE_TYPES})
        raise InputError(f"pose topic {topic!r} is not in the bag; pose topics: {', '.join(have) or 'none'}")
    msgtype = conns[0].msgtype
    if msgtype not in POSE_TYPES:
        kinds = ", ".join(t.replace("/msg/", "/") for t in POSE_TYPES[:4])
        raise InputError(f"pose topic {topic} has type {msgtype.replace('/msg/', '/')}, which is not a pose type ({kinds})")
    by_child: dict[str, list[tuple]] = {}
    for conn, bag_ns, raw in _messages(reader, conns, getattr(reader, "paths", ["the bag"])[0], topic):
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:
            raise InputError(f"pose topic {topic}: cannot read a {conn.msgtype} message ({exc})") from None
        if msgtype == "geometry_msgs/msg/PoseStamped":
            items = [("", msg.header, msg.pose.position, msg.pose.orientation)]
        elif msgtype == "nav_msgs/msg/Odometry":
            items = [(msg.child_frame_id, msg.header, msg.pose.pose.position, msg.pose.pose.orientation)]
        else:
            tfs = msg.transforms if hasattr(msg, "transforms") else [msg]
            items = [(tf.child_frame_id, tf.header, tf.transform.translation, tf.transform.rotation) for tf in tfs]
        for child, header, p, q in items:
            by_child.setdefault(str(child), []).append(
                (_stamp_ns(header, bag_ns), p.x, p.y, p.z, q.x, q.y, q.z, q.w)
            )
    is_tf = msgtype not in ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")
    if child_frame is not None and is_tf:
        if child_frame not in by_child:
            raise ParameterError("child_frame", f"pose topic {topic}: no transform with child_frame {child_frame!r}; "
                                                f"child frames: {', '.join(sorted(by_child)) or 'none'}")
        rows = by_child[child_frame]
    elif len(by_child) == 1:
        rows = next(iter(by_child.values()))
    elif not by_child:
        raise InputError(f"pose topic {topic} has no messages")
    else:
        if not is_tf:  # Odometry with several child frames: they all describe the same body
            rows = [r for v in by_child.values() for r in v]
        else:
            raise ParameterError("child_frame", f"pose topic {topic} has several child frames "
                                                f"({', '.join(sorted(by_child))}); choose one as child_frame")
    arr = np.array(sorted(rows, key=lambda r: r[0]), dtype=object)
    t_ns = arr[:, 0].astype(np.int64)
    vals = arr[:, 1:].astype(float)
    norm = np.linalg.norm(np.where(np.isfinite(vals[:, 3:]), vals[:, 3:], 0.0), axis=1)
    bad = ~np.isfinite(vals).all(axis=1) | (norm < 1e-9)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        what = "a non-finite position or orientation" if not np.isfinite(vals[k]).all() else "a zero quaternion"
        raise InputError(f"pose topic {topic}: the pose stamped {int(t_ns[k])} ns has {what} "
                         f"({int(bad.sum())} of {len(vals)} poses)")
    yaw, pitch, roll = quaternion_to_euler_rad(vals[:, 3], vals[:, 4], vals[:, 5], vals[:, 6])
    return {"t_ns": t_ns, "xyz": vals[:, :3], "yaw_rad": yaw, "pitch_rad": pitch, "roll_rad": roll}


def interpolate_poses(poses: dict[str, np.ndarray], t_ns: np.ndarray) -> dict[str, np.ndarray]:
    """Interpolate poses (from :func:`read_poses`) to stamps ``t_ns``.

    Position linearly; yaw, pitch and roll unwrapped, then linearly; outside
    the pose time range the nearest pose is used (``np.interp`` clamps).

    Returns
    -------
    dict
        ``x``, ``y``, ``z`` (m), ``heading_deg`` in [0, 360), ``pitch_deg``,
        ``roll_deg``, and ``gap_s``: how far (s) each stamp lies outside the
        pose time range (0 inside it).
    """
    pt = poses["t_ns"]
    t = np.asarray(t_ns, dtype=np.int64)
    # Interpolate on times relative to the first pose: float64 keeps ns precision there.
    rel_p = (pt - pt[0]).astype(np.float64)
    rel_t = (t - pt[0]).astype(np.float64)
    out: dict[str, np.ndarray] = {}
    for k, name in enumerate("xyz"):
        out[name] = np.interp(rel_t, rel_p, poses["xyz"][:, k])
    yaw = np.interp(rel_t, rel_p, np.unwrap(poses["yaw_rad"]))
    out["heading_deg"] = np.mod(np.degrees(yaw), 360.0)
    out["heading_deg"][out["heading_deg"] >= 360.0] = 0.0
    out["pitch_deg"] = np.degrees(np.interp(rel_t, rel_p, np.unwrap(poses["pitch_rad"])))
    out["roll_deg"] = np.degrees(np.interp(rel_t, rel_p, np.unwrap(poses["roll_rad"])))
    out["gap_s"] = np.maximum(np.maximum(rel_p[0] - rel_t, rel_t - rel_p[-1]), 0.0) / 1e9
    return out


# -- extraction ----------------------------------------------------------------------------------------


def _messages(reader: Any, conns: list, path: os.PathLike | str, topic: str) -> Iterator[tuple]:
    """``reader.messages(connections=conns)``, with a damaged file (found mid-way, as rosbags reads it) an InputError."""
    messages = reader.messages(connections=conns)
    n = 0
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as exc:  # rosbags (and the zstd, lz4 and struct code under it) raise several types
            detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(f"{path} is damaged: reading topic {topic} stopped after {n} message(s) "
                             f"({type(exc).__name__}: {detail})") from None
        n += 1
        yield item


def _image_connections(reader: Any, topic: str, path: Path) -> list:
    image_topics = sorted({c.topic for c in reader.connections if c.msgtype in IMAGE_TYPES})
    if not image_topics:
        have = sorted({f"{c.topic} ({c.msgtype.replace('/msg/', '/')})" for c in reader.connections})
        raise InputError(f"{path} has no image topics (sensor_msgs/Image or CompressedImage); topics: {', '.join(have) or 'none'}")
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise InputError(f"topic {topic!r} is not in {path}; image topics: {', '.join(image_topics)}")
    if conns[0].msgtype not in IMAGE_TYPES:
        raise InputError(f"topic {topic} in {path} has type {conns[0].msgtype.replace('/msg/', '/')}, not an image; "
                         f"image topics: {', '.join(image_topics)}")
    return conns


def iter_bag_images(
    reader: Any,
    topic: str,
    path: os.PathLike | str = "bag",
    every: int = 1,
    start_s: float | None = None,
    end_s: float | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(stamp_ns, rgb)`` for the selected images of ``topic`` from an open reader.

    ``start_s``/``end_s`` are seconds from the topic's first image stamp
    (inclusive start, exclusive end); ``every`` keeps every n-th image of that
    window, starting with its first.
    """
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ParameterError("every", f"`every` must be a whole number of at least 1, got {every}")
    conns = _image_connections(reader, topic, Path(path))
    first_ns: int | None = None
    k = 0
    for conn, bag_ns, raw in _messages(reader, conns, path, topic):
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:
            raise InputError(f"topic {topic} in {path}: cannot read a {conn.msgtype} message ({exc})") from None
        stamp = _stamp_ns(msg.header, bag_ns)
        if first_ns is None:
            first_ns = stamp
        rel_s = (stamp - first_ns) / 1e9
        if start_s is not None and rel_s < start_s:
            continue
        if end_s is not None and rel_s >= end_s:
            continue
        keep = k % every == 0
        k += 1
        if keep:
            yield stamp, decode_image_message(msg, topic)


def _check_span(start_s: float | None, end_s: float | None) -> None:
    for name, v in (("start_s", start_s), ("end_s", end_s)):
        if v is not None and not np.isfinite(v):
            raise ParameterError(name, f"{name} must be a finite number of seconds, got {v:g}")
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise ParameterError("end_s", f"end_s ({end_s:g} s) must be after start_s ({start_s:g} s)")


def extract_bag(
    bags: Sequence[os.PathLike | str],
    target: os.PathLike | str,
    topic: str,
    pose_topic: str | None = None,
    child_frame: str | None = None,
    every: int = 1,
    size: tuple[int, int] | None = None,
    gray: bool = False,
    start_s: float | None = None,
    end_s: float | None = None,
    overwrite: bool = False,
    image_format: str = "png",
    name: str | None = None,
    follow_symlinks: bool = False,
) -> dict:
    """Extract an image topic (with interpolated poses) from one or more bags into a dataset.

    Each bag is one sequence, named by the topic (``BAGNAME:TOPIC`` when several
    bags are given). Writes atomically through :class:`famcli.dataset.DatasetWriter`.
    Files of a ROS 2 bag folder that are links out of it are read only with
    ``follow_symlinks`` (recorded in run.json).

    Returns
    -------
    dict
        ``frames`` written, ``clamped`` (images outside the pose time range) and
        ``sequences``.
    """
    from famcli.dataset import DatasetWriter

    bags = [Path(b) for b in bags]
    if not bags:
        raise ParameterError("bags", "no bag given")
    _check_span(start_s, end_s)
    t_start = time.perf_counter()
    stats = {"frames": 0, "clamped": 0, "sequences": []}
    extra_meta = {"bag": {"topic": topic, "pose_topic": pose_topic, "child_frame": child_frame}}
    with DatasetWriter(target, name=name, source=[str(b) for b in bags], overwrite=overwrite,
                       image_format=image_format, extra_meta=extra_meta) as w:
        for bag in bags:
            seq = topic if len(bags) == 1 else f"{bag.stem or bag.name}:{topic}"
            with open_bag(bag, follow_symlinks) as reader:
                _image_connections(reader, topic, bag)  # fail on the topic before reading poses
                poses = read_poses(reader, pose_topic, child_frame) if pose_topic else None
                with progress(desc=f"{bag.name} {topic}", unit="frame") as bar:  # closed before an error prints
                    _extract_one(w, reader, bag, topic, seq, poses, every, start_s, end_s, size, gray, stats, bar)
            stats["sequences"].append(seq)
        write_run_json(
            w.tmp,
            inputs={str(b): _checksums(b) for b in bags},
            parameters={"topic": topic, "pose_topic": pose_topic, "child_frame": child_frame, "every": every,
                        "size": list(size) if size else None, "gray": gray, "start_s": start_s, "end_s": end_s,
                        "image_format": image_format, "follow_symlinks": follow_symlinks},
            timings_s={"extract": time.perf_counter() - t_start},
            frames=stats["frames"], clamped=stats["clamped"],
        )
    if stats["clamped"]:
        info(f"note: {stats['clamped']} image(s) lie outside the pose time range and got the nearest pose "
             "(see the pose_gap_s column)")
    stats.pop("first_image", None)
    return stats


def _checksums(bag: Path) -> dict:
    if bag.is_file():
        return {"path": str(bag), "sha256": sha256_file(bag)}
    return {"path": str(bag), "sha256": {f.name: sha256_file(f) for f in sorted(bag.iterdir()) if f.is_file()}}


def _extract_one(w, reader, bag, topic, seq, poses, every, start_s, end_s, size, gray, stats, bar) -> None:
    t0: int | None = None
    for stamp, rgb in iter_bag_images(reader, topic, bag, every, start_s, end_s):
        t0 = stamp if t0 is None else t0
        if size is not None:
            size = size_keeping_aspect(size, (rgb.shape[1], rgb.shape[0]))
            warn_aspect_change((rgb.shape[1], rgb.shape[0]), size, f"topic {topic} in {bag}")
        first = stats.setdefault("first_image", (rgb.shape, bag))
        if size is None and rgb.shape[:2] != first[0][:2]:
            # One dataset has one camera: frames of several sizes would fail every later command.
            raise ParameterError("size", f"topic {topic} in {bag} has a {rgb.shape[1]}x{rgb.shape[0]} image "
                                         f"(stamp {stamp} ns) after {first[0][1]}x{first[0][0]} ones (in {first[1]}): "
                                         "give a `size` WxH to resize every image to")
        img = rgb
        if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
            img = cv2.resize(img, tuple(size), interpolation=cv2.INTER_AREA)
        if gray:
            img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        fields: dict[str, Any] = {"sequence": seq, "t": (stamp - t0) / 1e9, "stamp_ns": int(stamp)}
        if poses is not None:
            p = interpolate_poses(poses, np.array([stamp]))
            fields.update({k: float(p[k][0]) for k in ("x", "y", "z", "heading_deg", "pitch_deg", "roll_deg")})
            gap = float(p["gap_s"][0])
            fields["pose_gap_s"] = gap
            stats["clamped"] += gap > 0
        w.add(img, **fields)
        stats["frames"] += 1
        bar.update(1)
    if t0 is None:
        span = "" if start_s is None and end_s is None else \
            f" from start_s {start_s if start_s is not None else 0:g} s to " + \
            ("the end" if end_s is None else f"end_s {end_s:g} s")
        raise ParameterError("start_s", f"no images selected from topic {topic} in {bag}{span}")
