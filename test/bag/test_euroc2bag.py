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

"""euroc2bag on the real V1_01 excerpt and on a tiny ASL folder: what is written is the files."""

from decimal import Decimal
from pathlib import Path
import re

import cv2
import numpy as np
import pytest
from rosbags.interfaces import QosDurability
from xirvio_ros.app.cli import main
from xirvio_ros.bag.conversion import EXTRINSIC_KEY, IMU_EXTRINSIC_KEY, scaled_projection
from xirvio_ros.bag.euroc2bag import R_BASE_BODY, T_BASE_BODY
from xirvio_ros.bag.reader import bag_custom_data, bag_topics, read_topics
from xirvio_ros.core.geometry import (
    make_pose,
    matrix_from_quat_xyzw,
    se3_inverse,
    se3_log,
    so3_exp,
)
from xirvio_ros.messages.convert import matrix_from_pose, matrix_from_transform, stamp_ns


EUROC = Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'euroc'
MICRO = EUROC / 'V1_01_easy_micro'
IMAGE, INFO = '/euroc/cam0/image_raw', '/euroc/cam0/camera_info'
IMU, TRUTH, TF = '/euroc/imu0', '/euroc/ground_truth/odom', '/tf_static'


def _convert(capsys, *args):
    rc = main(['euroc2bag', *(str(a) for a in args), '--quiet'])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _refused(capsys, out, *args):
    """Run euroc2bag expecting one error line and no bag; return the line."""
    rc, _, err = _convert(capsys, *args, '-o', out)
    assert rc == 1, err
    assert err.count('\n') == 1 and 'Traceback' not in err, err
    assert not Path(out).exists()
    return err.strip()


def _csv(path):
    """Return the data rows of an ASL csv as lists of strings (an independent reader)."""
    lines = Path(path).read_text().splitlines()
    return [line.split(',') for line in lines if line.strip() and not line.startswith('#')]


def _t_bs(path):
    """Return T_BS of a sensor.yaml by a regular expression (independent of the reader)."""
    found = re.search(r'data:\s*\[([^\]]*)\]', Path(path).read_text())
    return np.array([float(v) for v in found.group(1).split(',')]).reshape(4, 4)


def _quat(q):
    return matrix_from_quat_xyzw([q.x, q.y, q.z, q.w])


# The real excerpt ----------------------------------------------------------------------


@pytest.fixture(scope='module')
def micro():
    if not MICRO.is_dir():
        pytest.skip(f'the real EuRoC excerpt is not at {MICRO}')
    return MICRO


@pytest.fixture(scope='module')
def micro_bag(micro, tmp_path_factory):
    out = tmp_path_factory.mktemp('euroc') / 'v101'
    rc = main(['euroc2bag', str(micro), '-o', str(out), '--gt',
               str(micro / 'groundtruth_tum.txt'), '--quiet'])  # fmt: skip
    assert rc == 0
    return out


def test_real_frames_stamps_and_pixels(micro, micro_bag):
    rows = _csv(micro / 'mav0' / 'cam0' / 'data.csv')
    msgs = read_topics(micro_bag, [IMAGE, INFO])
    assert len(msgs[IMAGE]) == len(msgs[INFO]) == len(rows) == 95
    for (t_ns, img), (t_info, info), (stamp, _) in zip(msgs[IMAGE], msgs[INFO], rows, strict=True):
        assert t_ns == stamp_ns(img.header) == int(stamp) == t_info == stamp_ns(info.header)
        assert img.encoding == 'mono8' and img.header.frame_id == 'cam0_optical_frame'
        assert (img.width, img.height, img.step) == (752, 480, 752)
    png = micro / 'mav0' / 'cam0' / 'data' / rows[40][1]
    expected = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    assert bytes(msgs[IMAGE][40][1].data) == expected.tobytes()


def test_real_camera_info_is_sensor_yaml(micro_bag):
    info = read_topics(micro_bag, [INFO])[INFO][0][1]
    k = [[458.654, 0.0, 367.215], [0.0, 457.296, 248.375], [0.0, 0.0, 1.0]]
    np.testing.assert_array_equal(info.k.reshape(3, 3), k)
    np.testing.assert_array_equal(info.d, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0])
    assert info.distortion_model == 'plumb_bob' and (info.width, info.height) == (752, 480)
    np.testing.assert_array_equal(info.p.reshape(3, 4)[:, :3], k)
    np.testing.assert_array_equal(info.r.reshape(3, 3), np.eye(3))


def test_real_imu_is_the_csv(micro, micro_bag):
    rows = _csv(micro / 'mav0' / 'imu0' / 'data.csv')
    images = read_topics(micro_bag, [IMAGE])[IMAGE]
    first, last = images[0][0], images[-1][0]
    imus = read_topics(micro_bag, [IMU])[IMU]
    kept = [r for r in rows if first - 5_000_000 <= int(r[0]) <= last + 5_000_000]
    assert len(imus) == len(kept) == 942
    sigma_gyro, sigma_accel = 1.6968e-04 * np.sqrt(200.0), 2.0e-3 * np.sqrt(200.0)
    for (t_ns, msg), row in zip(imus, kept, strict=True):
        assert t_ns == stamp_ns(msg.header) == int(row[0])
        w, a = msg.angular_velocity, msg.linear_acceleration
        assert [w.x, w.y, w.z, a.x, a.y, a.z] == [float(v) for v in row[1:]]
        assert msg.header.frame_id == 'imu0_link' and msg.orientation_covariance[0] == -1
    np.testing.assert_allclose(msg.angular_velocity_covariance[[0, 4, 8]], sigma_gyro**2)
    np.testing.assert_allclose(msg.linear_acceleration_covariance[[0, 4, 8]], sigma_accel**2)


def test_real_static_tf_is_t_bs_in_base_link(micro, micro_bag):
    ((t_ns, msg),) = read_topics(micro_bag, [TF])[TF]
    assert t_ns == read_topics(micro_bag, [IMAGE])[IMAGE][0][0]
    assert bag_topics(micro_bag)[TF].qos[0].durability == QosDurability.TRANSIENT_LOCAL
    got = {tf.child_frame_id: matrix_from_transform(tf.transform) for tf in msg.transforms}
    assert {tf.header.frame_id for tf in msg.transforms} == {'base_link'}
    t_bs_cam = _t_bs(micro / 'mav0' / 'cam0' / 'sensor.yaml')
    t_bs_imu = _t_bs(micro / 'mav0' / 'imu0' / 'sensor.yaml')
    np.testing.assert_allclose(got['cam0_optical_frame'], T_BASE_BODY @ t_bs_cam, atol=1e-9)
    np.testing.assert_allclose(got['imu0_link'], T_BASE_BODY @ t_bs_imu, atol=1e-12)
    # base_link is REP-103: x forward (where the camera looks), y left, z up (at rest).
    assert (got['cam0_optical_frame'][:3, :3] @ [0, 0, 1])[0] > 0.99  # optical z: forward
    assert (got['cam0_optical_frame'][:3, :3] @ [1, 0, 0])[1] < -0.99  # optical x: right
    accel = np.array([[float(v) for v in r[4:]] for r in _csv(micro / 'mav0/imu0/data.csv')])
    up = got['imu0_link'][:3, :3] @ accel.mean(axis=0)
    assert up[2] > 0.9 * np.linalg.norm(up)  # gravity's reaction points along base z
    custom = bag_custom_data(micro_bag)
    for key, frame in ((EXTRINSIC_KEY, 'cam0_optical_frame'), (IMU_EXTRINSIC_KEY, 'imu0_link')):
        values = [float(v) for v in custom[key].strip('[]').split(',')]
        pose = make_pose(matrix_from_quat_xyzw(values[3:]), values[:3])
        np.testing.assert_allclose(pose, got[frame], atol=1e-8)


def test_real_ground_truth_is_the_tum_file(micro, micro_bag):
    lines = (micro / 'groundtruth_tum.txt').read_text().splitlines()
    rows = [line.split() for line in lines if not line.startswith('#')]
    truth = read_topics(micro_bag, [TRUTH])[TRUTH]
    assert len(truth) == len(rows) == 11
    poses = []
    for (t_ns, msg), row in zip(truth, rows, strict=True):
        assert t_ns == stamp_ns(msg.header) == int(Decimal(row[0]) * 10**9)
        assert (msg.header.frame_id, msg.child_frame_id) == ('world', 'base_link')
        v = [float(x) for x in row[1:]]
        t_world_body = make_pose(matrix_from_quat_xyzw(v[3:]), v[:3])
        expected = t_world_body @ se3_inverse(T_BASE_BODY)
        np.testing.assert_allclose(matrix_from_pose(msg.pose.pose), expected, atol=1e-9)
        poses.append(expected)
    dt = (truth[1][0] - truth[0][0]) * 1e-9
    twist = truth[1][1].twist.twist
    got = [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y,
           twist.angular.z]  # fmt: skip
    np.testing.assert_allclose(got, se3_log(se3_inverse(poses[0]) @ poses[1]) / dt, atol=1e-9)


def test_real_excerpt_has_no_cam1(micro, tmp_path, capsys):
    line = _refused(capsys, tmp_path / 'bag', micro, '--camera', 'cam1')
    assert 'no camera cam1' in line and 'cam1 is missing' in line and 'it has cam0' in line
    assert list(tmp_path.iterdir()) == []


def test_replay_runs_on_the_real_excerpt(micro_bag):
    from xirvio_ros.bag.replay import replay
    from xirvio_ros.core.shipped import default_model_path

    summary = replay(micro_bag, default_model_path(), truth_topic=TRUTH, progress=False)
    assert len(summary.estimates) > 40 and summary.matched > 0
    assert not any('ground truth' in w or '/tf_static' in w for w in summary.warnings)
    assert 'with distortion' in '\n'.join(summary.lines())


# A tiny ASL folder ---------------------------------------------------------------------

T0 = 1_403_715_273_262_142_976
FRAME_NS, IMU_NS = 50_000_000, 5_000_000
HW = (24, 40)
K4 = (30.5, 31.25, 19.5, 11.75)
D4 = (-0.25, 0.07, 0.0002, -0.0001)
T_BS_CAM = make_pose(so3_exp([0.1, -0.2, 1.5]), [0.02, -0.06, 0.01])


def _yaml_matrix(pose):
    rows = [', '.join(repr(float(v)) for v in row) for row in pose]
    return 'T_BS:\n  cols: 4\n  rows: 4\n  data: [' + ',\n         '.join(rows) + ']\n'


def camera_yaml(t_bs=T_BS_CAM, **fields):
    """Return a camera sensor.yaml as EuRoC writes it; ``fields`` replace the defaults."""
    values = {
        'rate_hz': '20',
        'resolution': f'[{HW[1]}, {HW[0]}]',
        'camera_model': 'pinhole',
        'intrinsics': '[' + ', '.join(map(str, K4)) + '] #fu, fv, cu, cv',
        'distortion_model': 'radial-tangential',
        'distortion_coefficients': '[' + ', '.join(map(str, D4)) + ']',
    }
    values.update(fields)
    head = '%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: test\n\n'
    return head + _yaml_matrix(t_bs) + ''.join(f'{k}: {v}\n' for k, v in values.items())


IMU_YAML = (
    '%YAML:1.0\nsensor_type: imu\ncomment: test\n' + _yaml_matrix(np.eye(4)) + 'rate_hz: 200\n'
    'gyroscope_noise_density: 1.6968e-04\naccelerometer_noise_density: 2.0000e-3\n'
)


def write_asl(root, frames=5, cameras=('cam0',)):
    """Write a tiny EuRoC ASL folder under ``root``; return what it holds."""
    mav0 = root / 'mav0'
    rng = np.random.default_rng(0)
    stamps = [T0 + i * FRAME_NS for i in range(frames)]
    images = {}
    for cam in cameras:
        (mav0 / cam / 'data').mkdir(parents=True)
        (mav0 / cam / 'sensor.yaml').write_text(camera_yaml())
        lines = ['#timestamp [ns],filename']
        for t in stamps:
            pixels = rng.integers(0, 256, HW, dtype=np.uint8)
            cv2.imwrite(str(mav0 / cam / 'data' / f'{t}.png'), pixels)
            images[(cam, t)] = pixels
            lines.append(f'{t},{t}.png')
        (mav0 / cam / 'data.csv').write_text('\n'.join(lines) + '\n')
    (mav0 / 'imu0').mkdir()
    (mav0 / 'imu0' / 'sensor.yaml').write_text(IMU_YAML)
    imu_t = list(range(T0 - IMU_NS, stamps[-1] + 2 * IMU_NS + 1, IMU_NS))
    imu = rng.normal(size=(len(imu_t), 6)) + [0.0, 0.0, 0.0, 9.8, 0.0, 0.0]
    lines = ['#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y,w_RS_S_z,a_RS_S_x [m s^-2],a_y,a_z']
    lines += [
        f'{t},' + ','.join(repr(float(v)) for v in row) for t, row in zip(imu_t, imu, strict=True)
    ]
    (mav0 / 'imu0' / 'data.csv').write_text('\n'.join(lines) + '\n')
    gt = mav0 / 'state_groundtruth_estimate0'
    gt.mkdir()
    gt_t = imu_t[1:-1]
    poses = [make_pose(so3_exp([0.01 * i, 0.3, -0.02 * i]), [1 + 0.01 * i, 2.0, 0.5])
             for i in range(len(gt_t))]  # fmt: skip
    lines = ['#timestamp, p_RS_R_x [m], ... q_RS_w [], ..., b_a_RS_S_z [m s^-2]']
    for t, pose in zip(gt_t, poses, strict=True):
        x, y, z, w = _quat_xyzw(pose)
        row = [*pose[:3, 3], w, x, y, z, *rng.normal(size=9)]
        lines.append(f'{t},' + ','.join(repr(float(v)) for v in row))
    (gt / 'data.csv').write_text('\n'.join(lines) + '\n')
    return {'stamps': stamps, 'images': images, 'imu_t': imu_t, 'imu': imu, 'gt_t': gt_t,
            'poses': poses, 'mav0': mav0}  # fmt: skip


def _quat_xyzw(pose):
    from xirvio_ros.core.geometry import quat_xyzw_from_matrix

    return quat_xyzw_from_matrix(pose[:3, :3])


@pytest.fixture
def asl(tmp_path):
    return write_asl(tmp_path / 'src')


def test_tiny_folder_round_trips_every_field(asl, tmp_path, capsys):
    out = tmp_path / 'bag'
    rc, printed, err = _convert(capsys, asl['mav0'], '-o', out, '--storage', 'sqlite3')
    assert rc == 0, err
    assert 'state_groundtruth_estimate0/data.csv' in printed and 'vio_node extrinsics' in printed
    msgs = read_topics(out, [IMAGE, INFO, IMU, TRUTH, TF])
    assert [t for t, _ in msgs[IMAGE]] == asl['stamps']
    for t, img in msgs[IMAGE]:
        assert bytes(img.data) == asl['images'][('cam0', t)].tobytes()
    info = msgs[INFO][0][1]
    fx, fy, cx, cy = K4
    np.testing.assert_array_equal(info.k.reshape(3, 3), [[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    np.testing.assert_array_equal(info.d, [*D4, 0.0])
    assert (info.height, info.width) == HW
    # The IMU: one sample period either side of the images, every field as written.
    keep = [i for i, t in enumerate(asl['imu_t'])
            if asl['stamps'][0] - IMU_NS <= t <= asl['stamps'][-1] + IMU_NS]  # fmt: skip
    assert [t for t, _ in msgs[IMU]] == [asl['imu_t'][i] for i in keep]
    for (_, msg), i in zip(msgs[IMU], keep, strict=True):
        w, a = msg.angular_velocity, msg.linear_acceleration
        assert [w.x, w.y, w.z, a.x, a.y, a.z] == list(asl['imu'][i])
    # The ground truth: base_link in the world, from the body poses.
    keep = [i for i, t in enumerate(asl['gt_t'])
            if asl['stamps'][0] - IMU_NS <= t <= asl['stamps'][-1] + IMU_NS]  # fmt: skip
    assert [t for t, _ in msgs[TRUTH]] == [asl['gt_t'][i] for i in keep]
    for (_, msg), i in zip(msgs[TRUTH], keep, strict=True):
        expected = asl['poses'][i] @ se3_inverse(T_BASE_BODY)
        np.testing.assert_allclose(matrix_from_pose(msg.pose.pose), expected, atol=1e-12)
    got = {
        tf.child_frame_id: matrix_from_transform(tf.transform) for tf in msgs[TF][0][1].transforms
    }
    np.testing.assert_allclose(got['cam0_optical_frame'], T_BASE_BODY @ T_BS_CAM, atol=1e-12)
    np.testing.assert_allclose(got['imu0_link'][:3, :3], R_BASE_BODY, atol=1e-15)


def test_base_link_is_rep_103_from_the_body_frame():
    # x forward = body z, y left = body -y, z up = body x; a proper rotation.
    assert np.linalg.det(R_BASE_BODY) == 1.0
    np.testing.assert_array_equal(R_BASE_BODY @ [1, 0, 0], [0, 0, 1])  # body x (up) -> z
    np.testing.assert_array_equal(R_BASE_BODY @ [0, 0, 1], [1, 0, 0])  # body z -> forward
    np.testing.assert_array_equal(R_BASE_BODY @ [0, 1, 0], [0, -1, 0])


def test_camera_frames_resize_and_tum_options(tmp_path, capsys):
    asl = write_asl(tmp_path / 'src', frames=6, cameras=('cam0', 'cam1'))
    tum = tmp_path / 'gt.txt'
    rows = [
        f'{Decimal(t) / 10**9} ' + ' '.join(repr(float(v)) for v in [*p[:3, 3], *_quat_xyzw(p)])
        for t, p in zip(asl['gt_t'], asl['poses'], strict=True)
    ]
    tum.write_text('# timestamp tx ty tz qx qy qz qw\n' + '\n'.join(rows) + '\n')
    out = tmp_path / 'bag'
    rc, _, err = _convert(capsys, tmp_path / 'src', '-o', out, '--camera', 'cam1', '--gt', tum,
                          '--resize', '12x20', '--frames', '1:4')  # fmt: skip
    assert rc == 0, err
    msgs = read_topics(out, ['/euroc/cam1/image_raw', '/euroc/cam1/camera_info', IMU, TRUTH])
    images = msgs['/euroc/cam1/image_raw']
    assert [t for t, _ in images] == asl['stamps'][1:4]
    assert (images[0][1].height, images[0][1].width) == (12, 20)
    info = msgs['/euroc/cam1/camera_info'][0][1]
    fx, fy, cx, cy = K4
    k = scaled_projection(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), HW, (12, 20))
    np.testing.assert_allclose(info.k.reshape(3, 3), k, atol=1e-12)
    np.testing.assert_array_equal(info.d, [*D4, 0.0])
    first, last = asl['stamps'][1], asl['stamps'][3]
    assert all(first - IMU_NS <= t <= last + IMU_NS for t, _ in msgs[IMU])
    assert msgs[IMU][0][0] == first - IMU_NS and msgs[IMU][-1][0] == last + IMU_NS
    for t, msg in msgs[TRUTH]:
        i = asl['gt_t'].index(t)
        expected = asl['poses'][i] @ se3_inverse(T_BASE_BODY)
        np.testing.assert_allclose(matrix_from_pose(msg.pose.pose), expected, atol=1e-12)
    # --overwrite replaces euroc2bag's own bag, never a folder of anything else.
    assert _convert(capsys, tmp_path / 'src', '-o', out, '--overwrite')[0] == 0
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'notes.txt').write_text('mine')
    rc, _, err = _convert(capsys, tmp_path / 'src', '-o', other, '--overwrite')
    assert rc == 1 and 'not a rosbag2 folder written by xirvio euroc2bag' in err
    assert (other / 'notes.txt').read_text() == 'mine'


# Bad input: one line naming the file and the line ----------------------------------------


def _edit(path, line_no, edit):
    lines = path.read_text().splitlines()
    lines[line_no - 1] = edit(lines[line_no - 1])
    path.write_text('\n'.join(lines) + '\n')


def _swap_stamps(path, a, b):
    lines = path.read_text().splitlines()
    lines[a - 1], lines[b - 1] = lines[b - 1], lines[a - 1]
    path.write_text('\n'.join(lines) + '\n')


def _field(index, value):
    def edit(line):
        parts = line.split(',')
        parts[index] = value
        return ','.join(parts)

    return edit


BAD_T_BS = np.diag([1.0, 1.0, 2.0, 1.0])
CASES = {
    'a missing IMU column': (
        'imu0/data.csv', lambda p: _edit(p, 3, lambda s: s.rsplit(',', 1)[0]), 3,
        'expected 7 fields',
    ),
    'a NaN in the IMU': ('imu0/data.csv', lambda p: _edit(p, 4, _field(5, 'nan')), 4,
                         'a_RS_S_y is nan; expected a finite number'),
    'a non-number in the IMU': ('imu0/data.csv', lambda p: _edit(p, 2, _field(1, 'x')), 2,
                                "w_RS_S_x 'x' is not a number"),
    'a missing truth column': (
        'state_groundtruth_estimate0/data.csv', lambda p: _edit(p, 6, lambda s: s[:s.rfind(',')]),
        6, 'expected 17 fields',
    ),
    'a non-unit quaternion': (
        'state_groundtruth_estimate0/data.csv', lambda p: _edit(p, 5, _field(4, '3.0')), 5,
        'has norm',
    ),
    'a NaN in the truth': (
        'state_groundtruth_estimate0/data.csv', lambda p: _edit(p, 3, _field(9, 'NaN')), 3,
        'v_RS_R_y is NaN',
    ),
    'decreasing camera stamps': ('cam0/data.csv', lambda p: _swap_stamps(p, 3, 4), 4,
                                 'does not increase (line 3 has'),
    'decreasing IMU stamps': ('imu0/data.csv', lambda p: _swap_stamps(p, 10, 11), 11,
                              'does not increase'),
    'a stamp that is no integer': ('cam0/data.csv', lambda p: _edit(p, 2, _field(0, '1.5e18')),
                                   2, "timestamp '1.5e18': expected integer nanoseconds"),
    'a missing image': ('cam0/data.csv', lambda p: _edit(p, 5, _field(1, 'gone.png')), 5,
                        'gone.png: no such image in'),
    'a T_BS that is no rotation': (
        'cam0/sensor.yaml', lambda p: p.write_text(camera_yaml(BAD_T_BS)), 9,
        'T_BS: the 3x3 part is not a rotation',
    ),
    'a T_BS of 15 numbers': (
        'cam0/sensor.yaml',
        lambda p: p.write_text(camera_yaml().replace('0.0, 1.0]', '1.0]')), 9,
        'data: expected 16 numbers (a row-major 4x4), got 15 entries',
    ),
    'a T_BS whose last row is not 0 0 0 1': (
        'imu0/sensor.yaml',
        lambda p: p.write_text(IMU_YAML.replace('0.0, 0.0, 0.0, 1.0]', '0.0, 0.0, 0.5, 1.0]')),
        7, 'T_BS: last row 0 0 0.5 1',
    ),
    'a fisheye camera': (
        'cam0/sensor.yaml', lambda p: p.write_text(camera_yaml(distortion_model='equidistant')),
        17, "distortion_model 'equidistant' is not supported",
    ),
    'three distortion numbers': (
        'cam0/sensor.yaml',
        lambda p: p.write_text(camera_yaml(distortion_coefficients='[0.1, 0.2, 0.3]')), 18,
        'distortion_coefficients: expected [k1, k2, p1, p2], got 3 entries',
    ),
    'intrinsics that are no camera': (
        'cam0/sensor.yaml', lambda p: p.write_text(camera_yaml(intrinsics='[0, 0, 10, 10]')),
        16, 'focal lengths must be > 0 px',
    ),
    'a resolution that is no size': (
        'cam0/sensor.yaml', lambda p: p.write_text(camera_yaml(resolution='[40.5, 24]')), 14,
        'resolution 40.5 x 24: expected integers',
    ),
    'no YAML': ('cam0/sensor.yaml', lambda p: p.write_text(camera_yaml() + 'x: [1, 2\n'), 19,
                'not YAML'),
    'an IMU folder for a camera': (
        'cam0/sensor.yaml', lambda p: p.write_text(IMU_YAML), 2,
        "sensor_type 'imu': expected camera",
    ),
}  # fmt: skip


@pytest.mark.parametrize('case', CASES)
def test_bad_input_is_one_line_naming_file_and_line(case, asl, tmp_path, capsys):
    name, spoil, line_no, said = CASES[case]
    path = asl['mav0'] / name
    spoil(path)
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'])
    assert f'{path}:{line_no}: ' in line and said in line, line


def test_a_bad_tum_file_is_named_with_its_line(asl, tmp_path, capsys):
    tum = tmp_path / 'gt.txt'
    tum.write_text(
        '# t x y z qx qy qz qw\n1403715273.26 1 2 3 0 0 0 1\n1403715273.3 1 2 3 0 0 1 1\n'
    )
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'], '--gt', tum)
    assert f'{tum}:3: rotation quaternion (x, y, z, w) (0, 0, 1, 1) has norm 1.41421' in line
    tum.write_text('1403715273.26 1 2 3 0 0 0 1\nsoon 1 2 3 0 0 0 1\n')
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'], '--gt', tum)
    assert f'{tum}:2: timestamp: expected a number of seconds' in line
    tum.write_text('1403715273.26 1 2 3 0 0 0\n')
    assert f'{tum}:1: expected 8 fields' in _refused(
        capsys, tmp_path / 'b', asl['mav0'], '--gt', tum
    )


def test_images_must_match_sensor_yaml(asl, tmp_path, capsys):
    image = asl['mav0'] / 'cam0' / 'data' / f'{asl["stamps"][2]}.png'
    cv2.imwrite(str(image), np.zeros((HW[0], HW[1] + 1), np.uint8))
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'])
    assert (
        f'{image}: 41x24 pixels' in line and 'cam0/sensor.yaml gives resolution [40, 24]' in line
    )
    cv2.imwrite(str(image), np.zeros((*HW, 3), np.uint8))
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'])
    assert f'{image}: uint8, 3 channel(s)' in line and 'grey' in line
    assert list(tmp_path.glob('.bag*')) == []  # no temporary folder left


def test_folders_that_are_missing_are_named(asl, tmp_path, capsys):
    line = _refused(capsys, tmp_path / 'bag', tmp_path / 'nowhere')
    assert 'nowhere: source folder not found' in line
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'], '--gt', tmp_path / 'no_gt.txt')
    assert 'no_gt.txt: ground-truth file not found' in line
    (asl['mav0'] / 'imu0' / 'data.csv').unlink()
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'])
    assert 'imu0/data.csv: file not found' in line


def test_a_ground_truth_of_another_sequence_is_refused(asl, tmp_path, capsys):
    tum = tmp_path / 'gt.txt'
    tum.write_text('1000.0 1 2 3 0 0 0 1\n1001.0 1 2 3 0 0 0 1\n')
    line = _refused(capsys, tmp_path / 'bag', asl['mav0'], '--gt', tum)
    assert f'{tum}: the ground truth spans' in line and 'do not overlap' in line


def test_help_names_every_option(capsys):
    with pytest.raises(SystemExit) as stop:
        main(['euroc2bag', '--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for option in ('--camera', '--gt', '--storage', '--compress', '--resize', '--frames',
                   '--overwrite'):  # fmt: skip
        assert option in out
