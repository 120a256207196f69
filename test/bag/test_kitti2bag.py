# Copyright 2026 xirvio_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""kitti2bag on real and synthetic KITTI: what is written is what the files say."""

import cv2
import numpy as np
import pytest
from rosbags.interfaces import QosDurability
from ruamel.yaml import YAML
from xirvio_ros.bag.kitti2bag import BagOptions, camera_topics, convert, scaled_projection
from xirvio_ros.bag.reader import bag_topics, read_topics
from xirvio_ros.core.geometry import matrix_from_euler_zyx, matrix_from_quat_xyzw, se3_inverse
from xirvio_ros.kitti.calib import read_cam_to_cam
from xirvio_ros.kitti.imu_mat import read_vsvio_imu
from xirvio_ros.kitti.oxts import read_oxts
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.kitti.raw import read_raw_drive
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.kitti.timestamps import DEFAULT_START_NS, read_times_ns, read_utc_stamps
from xirvio_ros.messages.convert import matrix_from_pose, matrix_from_transform, stamp_ns
from xirvio_ros.synth.imu import T_CAM_IMU


IMAGE, INFO = camera_topics(0)


def _quat_matrix(q):
    return matrix_from_quat_xyzw([q.x, q.y, q.z, q.w])


@pytest.fixture(scope='module', params=['mcap', 'sqlite3'])
def raw_bag(request, raw_drive, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / 'drive_0001'
    source = select_frames(open_source(raw_drive), None, None)
    summary = convert(source, out, BagOptions(storage=request.param), progress=False)
    return request.param, out, summary


def test_raw_bag_metadata_and_qos(raw_bag):
    storage, out, summary = raw_bag
    meta = YAML(typ='safe').load((out / 'metadata.yaml').read_text())
    meta = meta['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == storage
    topics = bag_topics(out)
    assert topics[IMAGE].count == 108 and topics['/kitti/oxts/imu'].count == 108
    (tf_qos,) = topics['/tf_static'].qos
    assert tf_qos.durability == QosDurability.TRANSIENT_LOCAL
    assert topics[IMAGE].qos[0].durability == QosDurability.VOLATILE
    assert summary.topics[0].count == 108 and summary.size_bytes > 0
    assert not list(out.parent.glob('.*partial*'))


def test_raw_bag_images_equal_pngs_and_stamps(raw_bag, raw_drive):
    _, out, _ = raw_bag
    msgs = read_topics(out, [IMAGE, INFO])
    stamps = read_utc_stamps(raw_drive / 'image_00' / 'timestamps.txt')
    pngs = sorted((raw_drive / 'image_00' / 'data').glob('*.png'))
    assert len(msgs[IMAGE]) == len(pngs) == len(stamps) == 108
    for (t_ns, img), (t_info, info), png, stamp in zip(
        msgs[IMAGE], msgs[INFO], pngs, stamps, strict=True
    ):
        assert t_ns == stamp_ns(img.header) == stamp == t_info == stamp_ns(info.header)
        assert img.encoding == 'mono8' and img.header.frame_id == 'camera_gray_left_optical_frame'
        assert bytes(img.data) == cv2.imread(str(png), cv2.IMREAD_UNCHANGED).tobytes()


def test_raw_bag_camera_info_equals_calibration(raw_bag, raw_drive):
    _, out, _ = raw_bag
    cam0 = read_cam_to_cam(raw_drive.parent / 'calib_cam_to_cam.txt')[0]
    infos = read_topics(out, [INFO])[INFO]
    for _, info in infos[:3] + infos[-1:]:
        assert (info.width, info.height) == cam0.size_rect_wh
        np.testing.assert_array_equal(info.p.reshape(3, 4), cam0.p_rect)
        np.testing.assert_array_equal(info.k.reshape(3, 3), cam0.p_rect[:, :3])
        np.testing.assert_array_equal(info.r.reshape(3, 3), np.eye(3))
        assert not np.any(info.d)


def test_raw_bag_imu_equals_oxts(raw_bag, raw_drive):
    _, out, _ = raw_bag
    oxts = read_oxts(raw_drive / 'oxts')
    imus = read_topics(out, ['/kitti/oxts/imu'])['/kitti/oxts/imu']
    assert len(imus) == 108
    samples = oxts.imu_samples()
    rpy = np.stack([oxts.field('roll'), oxts.field('pitch'), oxts.field('yaw')], axis=-1)
    for i, (t_ns, msg) in enumerate(imus):
        assert t_ns == stamp_ns(msg.header) == oxts.t_ns[i]
        acc, gyr = msg.linear_acceleration, msg.angular_velocity
        assert [acc.x, acc.y, acc.z, gyr.x, gyr.y, gyr.z] == list(samples[i])
        np.testing.assert_allclose(
            _quat_matrix(msg.orientation), matrix_from_euler_zyx(rpy[i]), atol=1e-12
        )
        assert msg.orientation_covariance[0] > 0 and msg.header.frame_id == 'imu_link'


def test_raw_bag_static_tf_equals_calibration_chain(raw_bag, raw_drive):
    _, out, _ = raw_bag
    drive = read_raw_drive(raw_drive)
    ((t_ns, msg),) = read_topics(out, ['/tf_static'])['/tf_static']
    got = {tf.child_frame_id: matrix_from_transform(tf.transform) for tf in msg.transforms}
    assert {tf.header.frame_id for tf in msg.transforms} == {'base_link'}
    # KITTI's rotations are printed to 7 digits, so the chain is orthonormal to about 1e-7 and
    # a quaternion (what TF holds) can only match it that closely.
    np.testing.assert_allclose(
        got['camera_gray_left_optical_frame'], se3_inverse(drive.t_cam_imu(0)), atol=1e-6
    )
    np.testing.assert_allclose(got['imu_link'], np.eye(4), atol=1e-15)
    assert t_ns == drive.cameras[0].t_ns[0]


def test_raw_bag_ground_truth_from_oxts(raw_bag):
    _, out, _ = raw_bag
    odoms = read_topics(out, ['/kitti/ground_truth/odom'])['/kitti/ground_truth/odom']
    assert len(odoms) == 108
    first = matrix_from_pose(odoms[0][1].pose.pose)
    np.testing.assert_allclose(first, np.eye(4), atol=1e-9)
    last = matrix_from_pose(odoms[-1][1].pose.pose)
    # The drive goes about 106 m forward along the car's initial heading.
    assert 100.0 < last[0, 3] < 112.0
    speed = odoms[50][1].twist.twist.linear.x
    assert 5.0 < speed < 15.0


@pytest.fixture(scope='module')
def synth_bag(synth_odometry, tmp_path_factory):
    out = tmp_path_factory.mktemp('synth_bag') / 'seq00'
    source = select_frames(open_source(synth_odometry, camera=0), None, None)
    convert(source, out, progress=False)
    return out


def test_synth_bag_imu_is_100hz(synth_bag, synth_odometry):
    frame_t = DEFAULT_START_NS + np.array(
        read_times_ns(synth_odometry / 'sequences' / '00' / 'times.txt')
    )
    msgs = read_topics(synth_bag, ['/kitti/oxts/imu', IMAGE])
    imu_t = np.array([t for t, _ in msgs['/kitti/oxts/imu']])
    assert [t for t, _ in msgs[IMAGE]] == list(frame_t)
    per_interval = [
        int(np.sum((imu_t >= a) & (imu_t < b)))
        for a, b in zip(frame_t[:-1], frame_t[1:], strict=True)
    ]
    assert per_interval == [10] * (frame_t.size - 1)
    mat = read_vsvio_imu(synth_odometry / 'imus' / '00.mat')
    got = [
        [msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z,
         msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]
        for _, msg in msgs['/kitti/oxts/imu']
    ]  # fmt: skip
    np.testing.assert_array_equal(np.array(got), mat)
    assert all(msg.orientation_covariance[0] == -1 for _, msg in msgs['/kitti/oxts/imu'])


def test_synth_bag_ground_truth_equals_pose_file(synth_bag, synth_odometry):
    poses = read_poses(synth_odometry / 'poses' / '00.txt').poses_w_cam
    msgs = read_topics(synth_bag, ['/kitti/ground_truth/odom', '/tf_static'])
    (tf,) = [t for t in msgs['/tf_static'][0][1].transforms if t.child_frame_id.startswith('cam')]
    t_base_cam = matrix_from_transform(tf.transform)
    # The chain calib.txt Tr + calib_imu_to_velo.txt gives back the synthetic rig.
    np.testing.assert_allclose(t_base_cam, se3_inverse(T_CAM_IMU), atol=1e-9)
    odoms = msgs['/kitti/ground_truth/odom']
    assert len(odoms) == poses.shape[0]
    for (_, odom), pose in zip(odoms, poses, strict=True):
        in_cam = se3_inverse(t_base_cam) @ matrix_from_pose(odom.pose.pose) @ t_base_cam
        np.testing.assert_allclose(in_cam, pose, atol=1e-9)


def test_resize_scales_images_and_projection(synth_odometry, tmp_path):
    source = select_frames(open_source(synth_odometry), 2, 6)
    out = tmp_path / 'small'
    summary = convert(source, out, BagOptions(resize_hw=(32, 64), compress=True), progress=False)
    image_topic, info_topic = camera_topics(2)
    msgs = read_topics(out, [image_topic, info_topic])
    assert len(msgs[image_topic]) == 4 and summary.storage == 'mcap + zstd'
    img, info = msgs[image_topic][0][1], msgs[info_topic][0][1]
    assert (img.height, img.width, img.encoding) == (32, 64, 'rgb8')
    expected = scaled_projection(source.frames.projection, (64, 128), (32, 64))
    np.testing.assert_allclose(info.k.reshape(3, 3), expected[:, :3])
    fx, cx = source.frames.projection[0, 0], source.frames.projection[0, 2]
    assert info.k[0] == pytest.approx(fx / 2) and info.k[2] == pytest.approx((cx + 0.5) / 2 - 0.5)
    stamps = [t for t, _ in msgs[image_topic]]
    assert stamps == list(source.frames.t_ns)


def test_synth_raw_layout_uses_100hz_extract_oxts(synth_raw, tmp_path):
    source = select_frames(open_source(synth_raw.parent.parent), None, None)
    assert source.frames.camera == 2 and 'extract' in source.imu.origin
    out = tmp_path / 'raw'
    convert(source, out, BagOptions(storage='sqlite3'), progress=False)
    topics = bag_topics(out)
    assert topics['/kitti/oxts/imu'].count >= 10 * (topics[camera_topics(2)[0]].count - 1)


def test_existing_bag_needs_overwrite(synth_odometry, tmp_path):
    source = select_frames(open_source(synth_odometry), 0, 3)
    out = tmp_path / 'bag'
    convert(source, out, progress=False)
    from xirvio_ros.core.errors import XirvioError

    with pytest.raises(XirvioError, match='--overwrite'):
        convert(source, out, progress=False)
    convert(select_frames(open_source(synth_odometry), 0, 5), out, overwrite=True, progress=False)
    assert bag_topics(out)[camera_topics(2)[0]].count == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']


def test_source_path_forms_agree(synth_odometry):
    by_root = open_source(synth_odometry)
    by_seq = open_source(synth_odometry / 'sequences' / '00')
    assert by_root.frames.paths == by_seq.frames.paths
    np.testing.assert_array_equal(by_root.imu.t_ns, by_seq.imu.t_ns)


def test_frame_range_keeps_truth_frame_and_brackets_imu(synth_odometry):
    whole = open_source(synth_odometry)
    source = select_frames(whole, 4, 9)
    assert source.frames.t_ns.size == 5
    np.testing.assert_array_equal(source.truth.t_odom_base, whole.truth.t_odom_base[4:9])
    assert source.imu.t_ns[0] <= source.frames.t_ns[0] <= source.imu.t_ns[1]
    assert source.imu.t_ns[-2] <= source.frames.t_ns[-1] <= source.imu.t_ns[-1]


def test_png_bytes_roundtrip_helper(tmp_path):
    # The converter's decoder returns RGB for colour files (OpenCV reads BGR).
    from xirvio_ros.bag.kitti2bag import read_image

    rgb = np.random.default_rng(1).integers(0, 256, (6, 7, 3), dtype=np.uint8)
    path = tmp_path / 'c.png'
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    np.testing.assert_array_equal(read_image(path, 3), rgb)


def test_odometry_through_raw_root(big_odometry, tmp_path):
    """Sequence 04 takes its stamps, IMU and extrinsic from raw drive 2011_09_30_drive_0016."""
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    raw_root = tmp_path / 'raw'
    cfg = SynthConfig(
        frames=271, height=24, width=48, seed=5, layout='raw', date='2011_09_30', drive='0016'
    )
    synthesize(cfg, raw_root, progress=False)
    odo = tmp_path / 'odo'
    big_odometry(odo, 271)
    (odo / 'sequences' / '00').rename(odo / 'sequences' / '04')
    (odo / 'imus' / '00.mat').unlink()
    source = select_frames(open_source(odo, raw_root=raw_root), None, None)
    drive = read_raw_drive(raw_root / '2011_09_30' / '2011_09_30_drive_0016_sync')
    np.testing.assert_array_equal(source.frames.t_ns, drive.cameras[2].t_ns)
    assert 'extract' in source.imu.origin and source.imu.rate_hz() == pytest.approx(100, rel=0.01)
    np.testing.assert_allclose(source.t_base_cam, se3_inverse(drive.t_cam_imu(2)), atol=1e-12)
    out = tmp_path / 'bag'
    convert(source, out, progress=False)
    stamps = [t for t, _ in read_topics(out, [camera_topics(2)[0]])[camera_topics(2)[0]]]
    assert stamps == list(drive.cameras[2].t_ns)


def test_bench_convert_reports_each_storage(synth_raw):
    from xirvio_ros.app.bench.convert import bench_convert

    result = bench_convert(synth_raw, repeats=1)
    assert result.frames == 12 and result.size_hw == (64, 128)
    assert set(result.convert_fps) == {'mcap', 'sqlite3', 'mcap + zstd'}
    assert result.decode_fps > 0 and all(v > 0 for v in result.convert_fps.values())
    assert 'ratio' in result.lines()[2]
