"""Writing ROS bags of images and poses (rosbags' writers): test recordings and rendered routes.

``write_image_bag`` writes ROS 1 bags or ROS 2 bags (sqlite3 or MCAP) with ``sensor_msgs`` Image or
CompressedImage messages and, optionally, ``geometry_msgs`` poses: the recordings no one has (a bag with
poses) are made with the library a robot would use, and read back by :mod:`famcli.sources.bag`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

import cv2
import numpy as np

from famcli.infra.errors import ParameterError
from famcli.sources.bag import yaw_to_quaternion

__all__ = ["write_image_bag"]


def _ros_time(typestore: Any, ns: int) -> Any:
    Time = typestore.types["builtin_interfaces/msg/Time"]
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _header(typestore: Any, ns: int, frame_id: str, ros1: bool, seq: int = 0) -> Any:
    Header = typestore.types["std_msgs/msg/Header"]
    if ros1:
        return Header(seq=seq, stamp=_ros_time(typestore, ns), frame_id=frame_id)
    return Header(stamp=_ros_time(typestore, ns), frame_id=frame_id)


def _image_msg(typestore: Any, header: Any, img: np.ndarray, encoding: str, compressed: str | None) -> Any:
    img = np.asarray(img)
    if compressed is not None:
        bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
        ext = {"jpeg": ".jpg", "jpg": ".jpg", "png": ".png"}.get(compressed)
        if ext is None:
            raise ParameterError("compressed", f"`compressed` must be None, 'jpeg' or 'png', got {compressed!r}")
        ok, buf = cv2.imencode(ext, bgr, [cv2.IMWRITE_JPEG_QUALITY, 95] if ext == ".jpg" else [])
        assert ok
        fmt = f"{encoding}; {'jpeg' if ext == '.jpg' else 'png'} compressed bgr8"
        return typestore.types["sensor_msgs/msg/CompressedImage"](header=header, format=fmt, data=buf.ravel())
    if encoding == "rgb8":
        data = img
    elif encoding == "bgr8":
        data = img[..., ::-1]
    elif encoding in ("mono8", "mono16"):
        data = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        if encoding == "mono16" and data.dtype == np.uint8:
            data = data.astype(np.uint16) * 257
        data = data.astype("<u2") if encoding == "mono16" else data.astype(np.uint8)
    else:
        raise ParameterError("encoding", f"`encoding` must be rgb8, bgr8, mono8 or mono16, got {encoding!r}")
    data = np.ascontiguousarray(data)
    h, w = data.shape[:2]
    step = data.strides[0]
    return typestore.types["sensor_msgs/msg/Image"](
        header=header, height=h, width=w, encoding=encoding, is_bigendian=0, step=step,
        data=data.view(np.uint8).ravel(),
    )


def _pose_msg(typestore: Any, header: Any, x, y, z, yaw_rad, pose_type: str, child_frame: str) -> Any:
    T = typestore.types
    qx, qy, qz, qw = yaw_to_quaternion(yaw_rad)
    q = T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)
    if pose_type in ("PoseStamped", "Odometry"):
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
                                           orientation=q)
        if pose_type == "PoseStamped":
            return T["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
        cov = np.zeros(36, dtype=np.float64)
        twist = T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                               angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=cov.copy())
        return T["nav_msgs/msg/Odometry"](header=header, child_frame_id=child_frame,
                                          pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                                          twist=twist)
    tf = T["geometry_msgs/msg/TransformStamped"](
        header=header, child_frame_id=child_frame,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z)), rotation=q))
    if pose_type == "TransformStamped":
        return tf
    if pose_type == "TFMessage":
        return T["tf2_msgs/msg/TFMessage"](transforms=[tf])
    raise ParameterError("pose_type", f"pose_type must be PoseStamped, Odometry, TransformStamped or TFMessage, "
                                      f"got {pose_type!r}")


def write_image_bag(
    path: os.PathLike | str,
    frames: Iterable[tuple[float, np.ndarray]],
    poses: Iterable[tuple[float, float, float, float, float]] | None = None,
    image_topic: str | None = "/camera/image",
    pose_topic: str = "/pose",
    kind: str = "ros2-sqlite3",
    compressed: str | None = None,
    encoding: str = "rgb8",
    pose_type: str = "PoseStamped",
    frame_id: str = "camera",
    pose_frame_id: str = "map",
    child_frame: str = "base_link",
    start_ns: int = 1_700_000_000_000_000_000,
    zero_header_stamps: bool = False,
) -> Path:
    """Write images (and poses) into a new ROS bag with rosbags' writers.

    Parameters
    ----------
    path : path-like
        ``NAME.bag`` for ROS 1; a folder to create for ROS 2. Must not exist.
    image_topic, pose_topic : str
        Topic names; ``image_topic=None`` writes a bag without images.
    frames : iterable of (t_s, image)
        Stamps in seconds after ``start_ns``; RGB uint8 images (greyscale or
        uint16 accepted for mono encodings). Streamed, not held in memory.
    poses : iterable of (t_s, x_m, y_m, z_m, yaw_rad), optional
        Written to ``pose_topic`` as ``pose_type`` (PoseStamped, Odometry,
        TransformStamped or TFMessage, with ``child_frame``).
    kind : {'ros2-sqlite3', 'ros2-mcap', 'ros1'}
    compressed : {None, 'jpeg', 'png'}
        Write ``sensor_msgs/CompressedImage`` (format ``"<encoding>; jpeg compressed bgr8"``).
    encoding : {'rgb8', 'bgr8', 'mono8', 'mono16'}
        ``sensor_msgs/Image`` encoding (mono16 stores 8-bit grey × 257).
    zero_header_stamps : bool
        Leave header stamps zero (readers then fall back to the bag time).

    Returns
    -------
    Path
        The bag written.
    """
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    ros1 = kind == "ros1"
    if kind not in ("ros1", "ros2-sqlite3", "ros2-mcap"):
        raise ParameterError("kind", f"`kind` must be ros1, ros2-sqlite3 or ros2-mcap, got {kind!r}")
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        from rosbags.typesys import get_types_from_msg

        typestore = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in typestore.fielddefs:  # Noetic's store lacks it; ROS 1 /tf uses it
            typestore.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        writer = W1(path)
        serialize = typestore.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer as W2

        typestore = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if kind == "ros2-mcap" else StoragePlugin.SQLITE3
        writer = W2(path, version=9, storage_plugin=plugin)
        serialize = typestore.serialize_cdr
    img_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    pose_msgtype = {"PoseStamped": "geometry_msgs/msg/PoseStamped", "Odometry": "nav_msgs/msg/Odometry",
                    "TransformStamped": "geometry_msgs/msg/TransformStamped",
                    "TFMessage": "tf2_msgs/msg/TFMessage"}.get(pose_type)
    if pose_msgtype is None:
        raise ParameterError("pose_type", f"pose_type must be PoseStamped, Odometry, TransformStamped or TFMessage, "
                                          f"got {pose_type!r}")
    with writer:
        img_conn = writer.add_connection(image_topic, img_type, typestore=typestore) if image_topic else None
        pose_conn = writer.add_connection(pose_topic, pose_msgtype, typestore=typestore) if poses is not None else None
        # Messages are written in time order across topics, as a recorder would.
        events: list[tuple[int, int, Any]] = []
        if poses is not None:
            for t_s, x, y, z, yaw in poses:
                events.append((start_ns + int(round(t_s * 1e9)), 1, (x, y, z, yaw)))
        pose_events = sorted(events, key=lambda e: e[0])
        pi = 0
        for seq, (t_s, img) in enumerate(frames if img_conn is not None else ()):
            ns = start_ns + int(round(t_s * 1e9))
            while pi < len(pose_events) and pose_events[pi][0] <= ns:
                _write_pose(writer, pose_conn, typestore, serialize, pose_events[pi], pose_type, pose_frame_id,
                            child_frame, ros1, zero_header_stamps)
                pi += 1
            header = _header(typestore, 0 if zero_header_stamps else ns, frame_id, ros1, seq)
            writer.write(img_conn, ns, serialize(_image_msg(typestore, header, img, encoding, compressed), img_type))
        for ev in pose_events[pi:]:
            _write_pose(writer, pose_conn, typestore, serialize, ev, pose_type, pose_frame_id, child_frame, ros1,
                        zero_header_stamps)
    return path


def _write_pose(writer, conn, typestore, serialize, event, pose_type, frame_id, child_frame, ros1, zero) -> None:
    ns, _, (x, y, z, yaw) = event
    header = _header(typestore, 0 if zero else ns, frame_id, ros1)
    msg = _pose_msg(typestore, header, x, y, z, yaw, pose_type, child_frame)
    writer.write(conn, ns, serialize(msg, msg.__msgtype__))
