"""ROS bag extraction: real CTU bags, and bags written with rosbags' writers (ROS 1, ROS 2 sqlite3/MCAP)."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import Dataset
from famcli.sources.bag import (
    extract_bag,
    interpolate_poses,
    list_topics,
    quaternion_to_euler_rad,
)
from famcli.sources.bag_writer import write_image_bag

RAW = "ctu-spot-bags/raw.bag"
QOI = "ctu-spot-bags/compressed.bag"
RAW_TOPIC = "/spot/camera/hand_color/image"


def _decode_ros1_image_by_hand(path: Path) -> tuple[int, np.ndarray]:
    """Parse the one sensor_msgs/Image of a ROS 1 bag from its serialized bytes (ROS 1 wire format)."""
    from rosbags.rosbag1 import Reader

    with Reader(path) as r:
        (_, _, raw), = list(r.messages())
    buf = bytes(raw)
    seq, sec, nsec, n = struct.unpack_from("<IIII", buf, 0)
    off = 16 + n
    height, width, n = struct.unpack_from("<III", buf, off)
    off += 12
    encoding = buf[off:off + n].decode()
    off += n
    _bigendian, step, n = struct.unpack_from("<BII", buf, off)
    off += 9
    assert encoding == "rgb8" and step == 3 * width
    data = np.frombuffer(buf, np.uint8, count=n, offset=off).reshape(height, width, 3)
    return sec * 1_000_000_000 + nsec, data


def _pattern(i: int, h: int = 24, w: int = 32) -> np.ndarray:
    """A smooth colour image that differs per frame (JPEG keeps it within a few levels)."""
    yy, xx = np.mgrid[0:h, 0:w]
    r = (xx * 255 // (w - 1)).astype(np.uint8)
    g = (yy * 255 // (h - 1)).astype(np.uint8)
    b = np.full((h, w), 20 * i + 10, np.uint8)
    return np.dstack([r, g, b])


def _gray(i: int, h: int = 24, w: int = 32) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx * 7 + yy * 3 + 11 * i) % 256).astype(np.uint8)


# -- real bags ---------------------------------------------------------------------------------------


def test_real_raw_bag_pixels_and_stamp(shared, tmp_path, cli):
    bag = shared(RAW)
    stamp_ns, expected = _decode_ros1_image_by_hand(bag)
    res = cli("--quiet", "extract", "bag", bag, "-o", tmp_path / "out", "--topic", RAW_TOPIC)
    assert res.exit_code == 0, res.stderr
    ds = Dataset.read(tmp_path / "out")
    assert len(ds) == 1
    img = ds.read_image(0)
    assert img.shape == (480, 640, 3)
    np.testing.assert_array_equal(img, expected)
    assert ds.frames["sequence"][0] == RAW_TOPIC
    assert int(ds.frames["stamp_ns"][0]) == stamp_ns == 1648052479616566426
    assert ds.frames["t"][0] == 0.0


def test_real_list_topics(shared, cli):
    topics = list_topics(shared(RAW))
    assert [(t.topic, t.msgtype, t.count) for t in topics] == [(RAW_TOPIC, "sensor_msgs/msg/Image", 1)]
    res = cli("extract", "bag", "--list", shared(QOI))
    assert res.exit_code == 0
    line = [l for l in res.stdout.splitlines() if "/qoi" in l][0].split()
    assert line == [RAW_TOPIC + "/qoi", "sensor_msgs/msg/CompressedImage", "1", "image"]


def test_real_qoi_bag_decodes_to_raw_pixels(shared, tmp_path):
    import qoi  # noqa: F401  (the optional decoder is a test dependency: this must not skip)
    _, expected = _decode_ros1_image_by_hand(shared(RAW))
    extract_bag([shared(QOI)], tmp_path / "q", RAW_TOPIC + "/qoi")
    np.testing.assert_array_equal(Dataset.read(tmp_path / "q").read_image(0), expected)


def test_real_qoi_without_decoder_is_a_clear_error(shared, tmp_path, cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "qoi", None)  # as on a machine without the optional package
    res = cli("extract", "bag", shared(QOI), "-o", tmp_path / "q", "--topic", RAW_TOPIC + "/qoi")
    assert_user_error(res, RAW_TOPIC + "/qoi", "qoi; rgb8")
    assert list(tmp_path.iterdir()) == []


# -- written bags: every storage × encoding ----------------------------------------------------------

KINDS = ["ros1", "ros2-sqlite3", "ros2-mcap"]
ENCODINGS = [("rgb8", None), ("bgr8", None), ("mono8", None), ("mono16", None), ("rgb8", "jpeg"), ("rgb8", "png")]


def _bag_path(tmp_path: Path, kind: str, name: str = "b") -> Path:
    return tmp_path / (f"{name}.bag" if kind == "ros1" else name)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("encoding, compressed", ENCODINGS)
def test_written_bag_pixels(tmp_path, kind, encoding, compressed):
    mono = encoding.startswith("mono")
    n = 6
    src = [_gray(i) for i in range(n)] if mono else [_pattern(i) for i in range(n)]
    if encoding == "mono16":
        # 16-bit values v·257 + 100 (at most 65535) must come back as round(v16 / 257) = v
        frames = [(0.1 * i, np.minimum(s.astype(np.int32) * 257 + 100, 65535).astype(np.uint16))
                  for i, s in enumerate(src)]
    else:
        frames = [(0.1 * i, s) for i, s in enumerate(src)]
    bag = write_image_bag(_bag_path(tmp_path, kind), frames, kind=kind, encoding=encoding, compressed=compressed)
    stats = extract_bag([bag], tmp_path / "out", "/camera/image")
    assert stats["frames"] == n
    ds = Dataset.read(tmp_path / "out")
    np.testing.assert_allclose(ds.frames["t"], 0.1 * np.arange(n), atol=1e-9)
    for i in range(n):
        got = ds.read_image(i).astype(int)
        want = (np.dstack([src[i]] * 3) if mono else src[i]).astype(int)
        if compressed == "jpeg":
            assert np.abs(got - want).mean() < 2.0 and np.abs(got - want).max() <= 16
        else:
            np.testing.assert_array_equal(got, want)


# -- poses -------------------------------------------------------------------------------------------


def _motion(t):
    """The analytic motion: x = 0.5 t, y = 0.2 − 0.1 t, z = 1, yaw = 165° + 30°/s · t (crosses 180°)."""
    t = np.asarray(t, float)
    return 0.5 * t, 0.2 - 0.1 * t, np.ones_like(t), np.radians(165.0 + 30.0 * t)


def _moving_bag(path, kind, pose_type="PoseStamped", image_times=None, **kw):
    image_times = 0.03 + 0.1 * np.arange(10) if image_times is None else image_times
    pose_times = 0.07 * np.arange(16)  # 0 … 1.05 s, a different rate from the images
    x, y, z, yaw = _motion(pose_times)
    poses = list(zip(pose_times, x, y, z, yaw))
    frames = [(t, _pattern(i)) for i, t in enumerate(image_times)]
    return write_image_bag(path, frames, poses, kind=kind, pose_type=pose_type, pose_topic="/odom", **kw)


@pytest.mark.parametrize("kind, pose_type", [("ros2-sqlite3", "PoseStamped"), ("ros1", "Odometry"),
                                             ("ros2-mcap", "TransformStamped"), ("ros1", "TFMessage")])
def test_poses_interpolated_to_image_stamps(tmp_path, kind, pose_type):
    bag = _moving_bag(_bag_path(tmp_path, kind), kind, pose_type)
    extract_bag([bag], tmp_path / "out", "/camera/image", pose_topic="/odom")
    f = Dataset.read(tmp_path / "out").frames
    t_img = 0.03 + 0.1 * np.arange(10)
    x, y, z, yaw = _motion(t_img)
    np.testing.assert_allclose(f["t"], t_img - t_img[0], atol=1e-9)
    np.testing.assert_allclose(f["x"], x, atol=1e-9)
    np.testing.assert_allclose(f["y"], y, atol=1e-9)
    np.testing.assert_allclose(f["z"], z, atol=1e-9)
    # linear yaw is interpolated exactly only after unwrapping across ±180°
    np.testing.assert_allclose(f["heading_deg"], np.mod(np.degrees(yaw), 360.0), atol=1e-6)
    assert (f["heading_deg"] > 180).sum() == 5 and (f["heading_deg"] < 180).sum() == 5
    np.testing.assert_allclose(f["pitch_deg"], 0.0, atol=1e-9)
    assert (f["pose_gap_s"].astype(float) == 0).all()  # extra columns are read as text


def test_images_outside_pose_range_get_nearest_pose(tmp_path):
    times = np.array([-0.2, 0.5, 1.25])  # before the first pose (0 s), inside, after the last (1.05 s)
    bag = _moving_bag(_bag_path(tmp_path, "ros1"), "ros1", image_times=times)
    stats = extract_bag([bag], tmp_path / "out", "/camera/image", pose_topic="/odom")
    assert stats["clamped"] == 2
    f = Dataset.read(tmp_path / "out").frames
    np.testing.assert_allclose(f["x"], [0.0, 0.25, 0.5 * 1.05], atol=1e-9)
    np.testing.assert_allclose(f["heading_deg"], [165.0, 180.0, 165.0 + 31.5], atol=1e-6)
    np.testing.assert_allclose(f["pose_gap_s"].astype(float), [0.2, 0.0, 0.2], atol=1e-9)


def test_zero_header_stamps_fall_back_to_bag_time(tmp_path):
    bag = _moving_bag(_bag_path(tmp_path, "ros2-sqlite3"), "ros2-sqlite3", zero_header_stamps=True)
    extract_bag([bag], tmp_path / "out", "/camera/image", pose_topic="/odom")
    f = Dataset.read(tmp_path / "out").frames
    t_img = 0.03 + 0.1 * np.arange(10)
    assert int(f["stamp_ns"][0]) == 1_700_000_000_000_000_000 + 30_000_000
    np.testing.assert_allclose(f["x"], 0.5 * t_img, atol=1e-9)


def test_quaternion_to_euler_matches_rotation_matrix():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    q = Rotation.random(50, random_state=rng).as_quat()  # x, y, z, w
    yaw, pitch, roll = quaternion_to_euler_rad(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    ref = Rotation.from_quat(q).as_euler("ZYX")  # intrinsic yaw, pitch, roll
    np.testing.assert_allclose(np.column_stack([yaw, pitch, roll]), ref, atol=1e-9)


def test_interpolate_poses_unwraps_by_hand():
    poses = {"t_ns": np.array([0, 1_000_000_000]), "xyz": np.array([[0.0, 0, 0], [2.0, 4, 0]]),
             "yaw_rad": np.radians([170.0, -170.0]), "pitch_rad": np.zeros(2), "roll_rad": np.zeros(2)}
    p = interpolate_poses(poses, np.array([250_000_000, 500_000_000]))
    np.testing.assert_allclose(p["heading_deg"], [175.0, 180.0])  # the short way round, not through 0°
    np.testing.assert_allclose(p["x"], [0.5, 1.0])
    np.testing.assert_allclose(p["y"], [1.0, 2.0])


def test_selection_every_start_end_size_gray(tmp_path, cli):
    frames = [(0.1 * i, _pattern(i)) for i in range(10)]
    bag = write_image_bag(tmp_path / "b.bag", frames, kind="ros1")
    res = cli("--quiet", "extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image",
              "--start", "0.15", "--end", "0.85", "--every", "2", "--size", "16x12", "--gray")
    assert res.exit_code == 0, res.stderr
    ds = Dataset.read(tmp_path / "out")
    # window holds frames 2..8 (0.2 … 0.8 s); every 2nd of them: 2, 4, 6, 8; t from the first selected
    np.testing.assert_allclose(ds.frames["t"], [0.0, 0.2, 0.4, 0.6], atol=1e-9)
    img = ds.read_image(0, gray=True)
    assert img.shape == (12, 16)
    # INTER_AREA by 2 averages 2×2 blocks; the greyscale of the pattern's top-left block, by hand
    block = _pattern(2)[:2, :2].astype(float).mean(axis=(0, 1))
    assert abs(int(img[0, 0]) - (0.299 * block[0] + 0.587 * block[1] + 0.114 * block[2])) <= 1.0


def test_tf_child_frame_selection(tmp_path, cli):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    path = tmp_path / "tf.bag"
    img_bag = write_image_bag(tmp_path / "img.bag", [(0.0, _pattern(0)), (1.0, _pattern(1))], kind="ros1")
    # a /tf topic with two child frames, as TransformStamped (base_link moves along x, camera along y)
    with Writer(path) as w:
        conn = w.add_connection("/tf", "geometry_msgs/msg/TransformStamped", typestore=ts)
        for k, t in enumerate([0.0, 1.0]):
            ns = 1_700_000_000_000_000_000 + int(t * 1e9)
            for child, pos in (("base_link", (2.0 * t, 0.0)), ("camera", (0.0, 3.0 * t))):
                msg = T["geometry_msgs/msg/TransformStamped"](
                    header=T["std_msgs/msg/Header"](seq=k, stamp=T["builtin_interfaces/msg/Time"](
                        sec=ns // 10**9, nanosec=ns % 10**9), frame_id="map"),
                    child_frame_id=child,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=pos[0], y=pos[1], z=0.0),
                        rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
                w.write(conn, ns, ts.serialize_ros1(msg, "geometry_msgs/msg/TransformStamped"))
    # a bag without any pose topic: the error says so
    res = cli("extract", "bag", img_bag, "-o", tmp_path / "o", "--topic", "/camera/image", "--pose-topic", "/tf")
    assert_user_error(res, "pose topic '/tf' is not in the bag", "pose topics: none")
    from famcli.sources.bag import open_bag, read_poses
    from famcli.infra.errors import InputError, ParameterError

    with open_bag(path) as r:
        # The library names its own parameter; the CLI says --child-frame (tests/test_bad_input_files.py).
        with pytest.raises(ParameterError, match="several child frames .*base_link, camera.*as child_frame") as err:
            read_poses(r, "/tf")
        assert err.value.param == "child_frame"
        with pytest.raises(InputError, match="child frames: base_link, camera"):
            read_poses(r, "/tf", child_frame="gripper")
        p = read_poses(r, "/tf", child_frame="camera")
    np.testing.assert_allclose(p["xyz"][:, 1], [0.0, 3.0])
    np.testing.assert_allclose(p["xyz"][:, 0], [0.0, 0.0])
    assert sorted(p for p in tmp_path.iterdir()) == sorted([path, img_bag])


# -- bad input (CLI): one Error line, nothing left behind --------------------------------------------


def _left(tmp_path: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in tmp_path.iterdir() if p.name not in keep)


def test_unknown_topic_lists_image_topics(tmp_path, cli):
    bag = _moving_bag(tmp_path / "m.bag", "ros1")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/cam")
    assert_user_error(res, "'/cam' is not in", "image topics: /camera/image")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/odom")
    assert_user_error(res, "not an image", "image topics: /camera/image")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image", "--pose-topic", "/pose")
    assert_user_error(res, "'/pose' is not in the bag", "pose topics: /odom")
    assert _left(tmp_path, {"m.bag"}) == []


def test_bag_without_image_topics(tmp_path, cli):
    bag = write_image_bag(tmp_path / "p", [], [(0.0, 0.0, 0.0, 0.0, 0.0)], image_topic=None, kind="ros2-mcap")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image")
    assert_user_error(res, "has no image topics", "/pose (geometry_msgs/PoseStamped)")
    assert _left(tmp_path, {"p"}) == []


def test_unsupported_pose_type(tmp_path, cli):
    bag = write_image_bag(tmp_path / "b.bag", [(0.0, _pattern(0))], kind="ros1")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image", "--pose-topic", "/camera/image")
    assert_user_error(res, "/camera/image has type sensor_msgs/Image, which is not a pose type")
    assert _left(tmp_path, {"b.bag"}) == []


def test_undecodable_compressed_image(tmp_path, cli):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    path = tmp_path / "h264"
    with Writer(path, version=9) as w:
        conn = w.add_connection("/cam/h264", "sensor_msgs/msg/CompressedImage", typestore=ts)
        msg = T["sensor_msgs/msg/CompressedImage"](
            header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c"),
            format="h264", data=np.frombuffer(b"\x00\x00\x00\x01garbage", np.uint8))
        w.write(conn, 1_000_000_000, ts.serialize_cdr(msg, "sensor_msgs/msg/CompressedImage"))
    res = cli("extract", "bag", path, "-o", tmp_path / "out", "--topic", "/cam/h264")
    assert_user_error(res, "topic /cam/h264", "'h264'")
    assert _left(tmp_path, {"h264"}) == []


@pytest.mark.parametrize("name, content", [("corrupt.bag", b"#ROSBAG V2.0\n\x00\x01garbage"),
                                           ("notes.txt", b"not a bag\n")])
def test_corrupt_or_non_bag_file(tmp_path, cli, name, content):
    bad = tmp_path / name
    bad.write_bytes(content)
    res = cli("extract", "bag", bad, "-o", tmp_path / "out", "--topic", "/camera/image")
    assert_user_error(res, str(bad))
    assert _left(tmp_path, {name}) == []


def test_truncated_bag(tmp_path, cli):
    bag = write_image_bag(tmp_path / "full.bag", [(0.1 * i, _pattern(i)) for i in range(4)], kind="ros1")
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    res = cli("extract", "bag", cut, "-o", tmp_path / "out", "--topic", "/camera/image")
    assert_user_error(res, "cut.bag")
    assert _left(tmp_path, {"full.bag", "cut.bag"}) == []


def test_existing_output_needs_overwrite(tmp_path, cli):
    bag = write_image_bag(tmp_path / "b.bag", [(0.0, _pattern(0)), (0.1, _pattern(1))], kind="ros1")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    res = cli("extract", "bag", bag, "-o", out, "--topic", "/camera/image")
    assert_user_error(res, "already exists", "--overwrite")
    assert (out / "keep.txt").read_text() == "mine"
    assert _left(tmp_path, {"b.bag", "out"}) == []
    res = cli("--quiet", "extract", "bag", bag, "-o", out, "--topic", "/camera/image", "--overwrite")
    assert res.exit_code == 0
    assert len(Dataset.read(out)) == 2 and not (out / "keep.txt").exists()


def test_several_bags_are_several_sequences(tmp_path, cli):
    b1 = write_image_bag(tmp_path / "one.bag", [(0.0, _pattern(0)), (0.5, _pattern(1))], kind="ros1")
    b2 = write_image_bag(tmp_path / "two", [(2.0, _pattern(2)), (2.25, _pattern(3)), (2.5, _pattern(4))])
    res = cli("--quiet", "extract", "bag", b1, b2, "-o", tmp_path / "out", "--topic", "/camera/image")
    assert res.exit_code == 0, res.stderr
    ds = Dataset.read(tmp_path / "out")
    assert ds.sequences() == ["one:/camera/image", "two:/camera/image"]
    np.testing.assert_allclose(ds.frames["t"], [0.0, 0.5, 0.0, 0.25, 0.5], atol=1e-9)  # per sequence
    assert list(ds.frames["index"]) == [0, 1, 0, 1, 2]
    np.testing.assert_array_equal(ds.read_image(4), _pattern(4))


def test_missing_topic_option_without_image_topics(tmp_path, cli):
    # (One image topic is taken without --topic, several are listed: the two tests below.)
    bag = write_image_bag(tmp_path / "p", [], [(0.0, 0.0, 0.0, 0.0, 0.0)], image_topic=None, kind="ros2-mcap")
    res = cli("extract", "bag", bag, "-o", tmp_path / "out")
    # no --topic could help: said as the bag's content, not as a missing option (issue 26)
    assert_user_error(res, "p has no image topics", "nothing to extract; topics: /pose")
    res = cli("extract", "bag", "--list", tmp_path / "nothing.bag")
    assert_user_error(res, "bag not found")
    assert _left(tmp_path, {"p"}) == []


def test_the_only_image_topic_is_taken_and_named(tmp_path, cli):
    bag = _moving_bag(tmp_path / "m.bag", "ros1")  # images on /camera/image, poses on /odom
    res = cli("extract", "bag", bag, "-o", tmp_path / "out", "--pose-topic", "/odom")
    assert res.exit_code == 0, res.stderr
    assert "using image topic /camera/image, the only one in the bag" in res.stderr
    ds = Dataset.read(tmp_path / "out")
    assert len(ds) == 10
    np.testing.assert_array_equal(ds.read_image(3), _pattern(3))


def test_several_image_topics_need_topic(tmp_path, cli):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    path = tmp_path / "two"
    with Writer(path, version=9) as w:
        for topic in ("/left/image", "/right/image"):
            conn = w.add_connection(topic, "sensor_msgs/msg/Image", typestore=ts)
            img = _pattern(0)
            msg = T["sensor_msgs/msg/Image"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                                frame_id="camera"),
                height=img.shape[0], width=img.shape[1], encoding="rgb8", is_bigendian=0,
                step=img.shape[1] * 3, data=img.reshape(-1))
            w.write(conn, 10**9, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    res = cli("extract", "bag", path, "-o", tmp_path / "out")
    assert_user_error(res, "missing option --topic", "image topics: /left/image, /right/image")
    assert _left(tmp_path, {"two"}) == []
