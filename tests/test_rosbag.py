"""``ltlkit check FORMULA BAG --topic T``: ROS 2 bags (sqlite3 and MCAP) and ROS 1 bags written
here with ``rosbags``, checked end to end through the CLI."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ltlkit.cli import main
from ltlkit.errors import BagError

rosbags = pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from ltlkit._rosbag import read_bag  # noqa: E402

# start -> the bowl at (0.5, 0.21), avoiding the stove; then a run that passes the stove
SAFE = [(0.1, 0.1), (0.3, 0.15), (0.5, 0.21)]
HOT = [(0.1, 0.1), (0.3, 0.4), (0.5, 0.6), (0.5, 0.21)]
T0 = 1_700_000_000  # header stamps: seconds since the epoch, as a robot writes them


def _odometry(store, x: float, y: float, t: float, *, ros1: bool = False):
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9))
    seq = {"seq": 0} if ros1 else {}  # a ROS 1 header has a sequence number
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="odom", **seq)
    point = types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0)
    quat = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = types["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    vec = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = types["geometry_msgs/msg/Twist"](linear=vec, angular=vec)
    cov = np.zeros(36)
    return types["nav_msgs/msg/Odometry"](
        header=header, child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))


def _write(path: Path, points, kind: str, *, step: float = 0.5) -> Path:
    """A bag with /odom (Odometry, stamped every ``step`` s) and /chatter (String)."""
    odom, string = "nav_msgs/msg/Odometry", "std_msgs/msg/String"
    if kind == "ros1":
        store = get_typestore(Stores.ROS1_NOETIC)
        with Writer1(path) as writer:
            c_odom = writer.add_connection("/odom", odom, typestore=store)
            c_chat = writer.add_connection("/chatter", string, typestore=store)
            writer.write(c_chat, T0 * 10**9, store.serialize_ros1(
                store.types[string](data="hello"), string))
            for i, (x, y) in enumerate(points):
                t = T0 + step * i
                writer.write(c_odom, round(t * 1e9) + 1000,  # recorded a bit after the stamp
                             store.serialize_ros1(_odometry(store, x, y, t, ros1=True), odom))
        return path
    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as writer:
        c_odom = writer.add_connection("/odom", odom, typestore=store)
        c_chat = writer.add_connection("/chatter", string, typestore=store)
        writer.write(c_chat, T0 * 10**9, store.serialize_cdr(store.types[string](data="hi"),
                                                              string))
        for i, (x, y) in enumerate(points):
            t = T0 + step * i
            writer.write(c_odom, round(t * 1e9) + 1000,
                         store.serialize_cdr(_odometry(store, x, y, t), odom))
    return path


KINDS = [("sqlite3", "run"), ("mcap", "run"), ("ros1", "run.bag")]


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_bags_checked_end_to_end(tmp_path, capsys, kind, name):
    safe = _write(tmp_path / f"safe-{name}", SAFE, kind)
    hot = _write(tmp_path / f"hot-{name}", HOT, kind)
    spec = "G !stove & F bowl"
    assert main(["check", spec, str(safe), "--topic", "/odom"]) == 0
    assert capsys.readouterr().out.startswith("satisfied (step 2, finite)")
    assert main(["check", spec, str(hot), "--topic", "/odom", "--field",
                 "pose.pose.position", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"] == "violated" and doc["step"] == 2 and "stove" in doc["valuation"]


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_times_are_the_header_stamps_and_resample(tmp_path, kind, name):
    bag = _write(tmp_path / name, SAFE, kind, step=0.5)
    traj = read_bag(bag, "/odom", dim=2)
    assert traj.points.shape == (3, 2)
    np.testing.assert_allclose(traj.times, T0 + np.array([0.0, 0.5, 1.0]), rtol=0, atol=1e-6)
    np.testing.assert_allclose(traj.points, SAFE)
    assert read_bag(bag, "/odom").dim == 3  # z kept unless the workspace is 2-D
    fine = read_bag(bag, "/odom", dim=2, resample=0.1)
    assert fine.T == 11 and fine.dt == pytest.approx(0.1)
    # t0 + 0.5 s is the second message; t0 + 0.2 s is interpolated
    np.testing.assert_allclose(fine.points[5], SAFE[1], atol=1e-6)
    np.testing.assert_allclose(fine.points[2], [0.18, 0.12], atol=1e-6)
    xy = read_bag(bag, "/odom", field="pose.pose.position.x,pose.pose.position.y")
    np.testing.assert_allclose(xy.points, SAFE)


def test_the_mcap_file_itself_and_the_sqlite3_file_itself(tmp_path, capsys):
    mcap = next(_write(tmp_path / "m", SAFE, "mcap").glob("*.mcap"))
    db3 = next(_write(tmp_path / "s", SAFE, "sqlite3").glob("*.db3"))
    for path in (mcap, db3):
        assert main(["check", "F bowl", str(path), "--topic", "/odom"]) == 0
    assert capsys.readouterr().out.count("satisfied (step 2") == 2


@pytest.mark.parametrize(("argv", "words"), [
    (["--topic", "/scan"], ["no topic '/scan'", "/chatter (std_msgs/msg/String, 1 messages)",
                            "/odom (nav_msgs/msg/Odometry, 3 messages)"]),
    ([], ["give the topic to read (--topic)", "/odom (nav_msgs/msg/Odometry"]),
    (["--topic", "/odom", "--field", "pose.pose.place"], ["no field 'pose.pose.place'",
                                                         "Odometry"]),
    (["--topic", "/chatter"], ["no point field found in", "give --field", "data"]),
    (["--topic", "/chatter", "--field", "data"], ["is not numbers"]),
    (["--topic", "/odom", "--resample", "0"], ["--resample must be a positive number"]),
])
def test_bad_topic_or_field_exits_2_listing_what_there_is(tmp_path, capsys, argv, words):
    bag = _write(tmp_path / "run", SAFE, "mcap")
    assert main(["check", "F bowl", str(bag), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ltlkit: error: {bag}") or "--resample" in err
    for word in words:
        assert word in err


def test_a_wrong_topic_is_a_typed_error_with_the_topics(tmp_path):
    bag = _write(tmp_path / "run.bag", SAFE, "ros1")
    with pytest.raises(BagError, match="no topic '/scan'") as info:
        read_bag(bag, "/scan")
    assert info.value.topics == ("/chatter", "/odom")
    with pytest.raises(BagError, match="cannot read the bag"):
        (tmp_path / "junk.bag").write_bytes(b"not a bag")
        read_bag(tmp_path / "junk.bag", "/odom")
    csv = tmp_path / "t.csv"
    csv.write_text("x,y\n0.1,0.1\n")
    assert main(["check", "F bowl", str(csv), "--topic", "/odom"]) == 2
