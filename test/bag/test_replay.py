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


"""``xirvio replay`` on bags from outside the project: topics, frames, truth, reports."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from xirvio_ros.app.cli import main
from xirvio_ros.bag.reader import BAG_READS, bag_topics, iter_messages, read_topics
from xirvio_ros.bag.replay import replay, static_transforms
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose, quat_xyzw_from_matrix
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import imu_to_numpy, stamp_ns
from xirvio_ros.runtime.extrinsic import chain


GT = '/kitti/ground_truth/odom'
IMU = '/kitti/oxts/imu'
IMAGE = '/kitti/camera_color_left/image_raw'
INFO = '/kitti/camera_color_left/camera_info'
#: The IMU turned x up, y right, z forward (as EuRoC's): columns are its axes in base_link.
R_BASE_IMU_X_UP = np.array([[0.0, 0, 1], [0, -1, 0], [1, 0, 0]])
TYPES = m.rosbags_types()


def _rewrite(
    src: Path, dst: Path, rename=None, drop=(), imu_rot=None, trailing_imu_s=0.0,
    tf_static_last=False, info_k=None,
):  # fmt: skip
    """
    Copy the bag ``src`` to ``dst``, changed.

    ``rename`` maps topics to new names, ``drop`` leaves topics out, ``imu_rot`` (the IMU's
    orientation in base_link) turns the IMU samples into a frame ``imu_turned`` and adds
    ``base_link -> imu_turned`` to ``/tf_static``; ``trailing_imu_s`` adds IMU after the images;
    ``tf_static_last`` moves ``/tf_static`` after everything else; ``info_k`` replaces the K
    of every CameraInfo.
    """
    rename = rename or {}
    have = bag_topics(src)
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            t: writer.add_connection(
                rename.get(t, t), i.msgtype, typestore=ts.TYPESTORE, offered_qos_profiles=i.qos
            )
            for t, i in have.items()
            if t not in drop
        }
        last_imu, statics, t_end = None, [], 0
        for topic, t_log, msg in iter_messages(src, list(conns)):
            t_end = max(t_end, t_log)
            if topic == '/tf_static' and tf_static_last:
                statics.append(msg)
                continue
            if topic == IMU:
                sample = imu_to_numpy(msg)
                frame = msg.header.frame_id
                if imu_rot is not None:
                    sample = np.concatenate([imu_rot.T @ sample[:3], imu_rot.T @ sample[3:]])
                    frame = 'imu_turned'
                msg = m.imu(TYPES, stamp_ns(msg.header), frame, sample, None)
                last_imu = (t_log, sample, frame)
            elif topic == INFO and info_k is not None:
                msg.k = np.asarray(info_k, dtype=np.float64)
            elif topic == '/tf_static' and imu_rot is not None:
                turned = m.transform(
                    TYPES, t_log, 'base_link', 'imu_turned', make_pose(imu_rot, [0, 0, 0])
                )
                msg = m.tf_message(TYPES, list(msg.transforms) + [turned])
            writer.write(conns[topic], t_log, ts.serialize(msg, have[topic].msgtype))
        t_log, sample, frame = last_imu
        for i in range(1, int(trailing_imu_s * 100) + 1):  # 100 Hz
            t = t_log + i * 10_000_000
            t_end = max(t_end, t)
            writer.write(conns[IMU], t, ts.serialize(m.imu(TYPES, t, frame, sample, None), ts.IMU))
        for i, msg in enumerate(statics, 1):
            writer.write(conns['/tf_static'], t_end + i, ts.serialize(msg, ts.TF_MESSAGE))
    return dst


@pytest.fixture(scope='module')
def original(tiny_model, synth_bag):
    return replay(synth_bag, tiny_model, progress=False)


def test_bag_without_truth_or_tf_replays_and_writes(tiny_model, synth_bag, tmp_path):
    bag = _rewrite(
        synth_bag, tmp_path / 'bare', {IMAGE: '/cam0/image_raw', INFO: '/cam0/camera_info',
                                       IMU: '/imu0'}, drop=(GT, '/tf_static'),
        trailing_imu_s=5.0,
    )  # fmt: skip
    summary = replay(bag, tiny_model, tmp_path / 'out', progress=False)
    text = '\n'.join(summary.lines())
    assert len(summary.estimates) == 9 and summary.metrics is None
    assert 'no ground truth: the bag has no /kitti/ground_truth/odom' in text
    assert 'camera extrinsic taken as the identity' in text and 'IMU taken as already' in text
    out = read_topics(tmp_path / 'out', ['/xirvio/odom'])
    assert len(out['/xirvio/odom']) == 9
    # The real-time factor is over the 1.1 s of images, not the 5 s of IMU after them.
    assert summary.bag_seconds == pytest.approx(1.1, abs=1e-6)
    assert f'over {summary.bag_seconds:.1f} s of images' in text


def test_renamed_truth_topic(tiny_model, synth_bag, tmp_path):
    bag = _rewrite(synth_bag, tmp_path / 'renamed', {GT: '/gt/odom'})
    picked = replay(bag, tiny_model, progress=False)  # the bag's one pose topic, said so
    assert picked.metrics is not None and picked.matched == 12
    assert any(
        "ground truth from /gt/odom, the bag's one pose topic" in w for w in picked.warnings
    )
    missing = replay(bag, tiny_model, truth_topic='/gt/none', progress=False)
    assert missing.metrics is None
    assert any('pose topics: /gt/odom; pass --gt-topic' in w for w in missing.warnings)
    found = replay(bag, tiny_model, truth_topic='/gt/odom', progress=False)
    assert found.metrics is not None and found.matched == 12


def test_short_drive_gives_the_reason_ate_and_rmses(original):
    summary = original
    line = next(x for x in summary.lines() if 'against the ground truth' in x)
    assert 'nan' not in line
    assert 'no t_rel/r_rel: they need a drive of at least 100 m' in line
    assert 'ATE' in line and 't_rmse' in line and 'r_rmse' in line
    assert summary.truth_length_m < 100 and np.isfinite(summary.ate_m) and summary.ate_m > 0


def test_imu_turned_x_up_with_its_tf_gives_the_same_estimates(
    tiny_model, synth_bag, tmp_path, original
):
    bag = _rewrite(synth_bag, tmp_path / 'x_up', imu_rot=R_BASE_IMU_X_UP)
    turned = replay(bag, tiny_model, progress=False)
    np.testing.assert_allclose(
        [e.pose for e in turned.estimates], [e.pose for e in original.estimates], atol=1e-5
    )
    assert not any('IMU' in w for w in turned.warnings)


def test_cli_frames_and_truth_options(tiny_model, synth_bag, tmp_path, capsys, original):
    bag = _rewrite(synth_bag, tmp_path / 'x_up_no_tf', {GT: '/gt'}, drop=('/tf_static',),
                   imu_rot=R_BASE_IMU_X_UP)  # fmt: skip
    q = quat_xyzw_from_matrix(R_BASE_IMU_X_UP)
    t_base_cam = chain(
        static_transforms(synth_bag), 'base_link', 'camera_color_left_optical_frame'
    )
    qc = quat_xyzw_from_matrix(t_base_cam[:3, :3])
    args = ['replay', str(bag), '--model', str(tiny_model), '--quiet']
    args += ['--plots', str(tmp_path / 'plots')]
    args += ['--gt-topic', '/gt', '--imu-extrinsic', '0', '0', '0', *map(str, q)]
    args += ['--extrinsic', *map(str, t_base_cam[:3, 3]), *map(str, qc)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert 'against the ground truth (12 frames' in text and 'warning' not in text
    assert f'{original.metrics.t_rmse:.4f} m' in text  # the same estimates as the original


def test_tf_static_after_the_images_gives_the_same_estimates(
    tiny_model, synth_bag, tmp_path, original
):
    bag = _rewrite(synth_bag, tmp_path / 'late_tf', tf_static_last=True)
    late = replay(bag, tiny_model, tmp_path / 'out', progress=False)
    assert late.warnings == original.warnings == []
    assert [e.t_ns for e in late.estimates] == [e.t_ns for e in original.estimates]
    # Up to float32 rounding: MKL picks its thread count by the machine's load (MKL_DYNAMIC),
    # which changes the order of its sums between two runs (2.6e-8 seen under load).
    np.testing.assert_allclose(
        [e.pose for e in late.estimates], [e.pose for e in original.estimates], atol=1e-6
    )
    assert len(read_topics(tmp_path / 'out', ['/tf_static'])['/tf_static']) == 1


def test_the_bag_is_opened_and_read_once(tiny_model, synth_bag, tmp_path):
    before = replace(BAG_READS)  # the process's counts so far
    replay(synth_bag, tiny_model, tmp_path / 'out', progress=False)
    opened, passes = BAG_READS.opened - before.opened, BAG_READS.passes - before.passes
    assert (opened, passes) == (1, 1)


def test_image_topic_without_messages_is_one_error(tiny_model, synth_bag, tmp_path):
    from xirvio_ros.core.errors import XirvioError

    image = '/kitti/camera_color_left/image_raw'
    bag = tmp_path / 'no_images'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection(image, ts.IMAGE, typestore=ts.TYPESTORE)  # advertised, never sent
        imu = writer.add_connection(IMU, ts.IMU, typestore=ts.TYPESTORE)
        for _, t_log, msg in iter_messages(synth_bag, [IMU]):
            writer.write(imu, t_log, ts.serialize(msg, ts.IMU))
    with pytest.raises(XirvioError, match=f'no message on {image}'):
        replay(bag, tiny_model, intrinsics=(100.0, 100.0, 63.5, 31.5), progress=False)


def test_calibrated_model_publishes_its_uncertainty(tiny_model, calibrated_model, synth_bag):
    plain = replay(synth_bag, tiny_model, seed=0, progress=False)
    cal = replay(synth_bag, calibrated_model, seed=0, progress=False)
    # the same network: the same poses; only the covariances differ
    for a, b in zip(plain.estimates, cal.estimates, strict=True):
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-7)  # float noise of two loads
    twist = np.array([e.twist_cov for e in cal.estimates])  # [N, 6, 6]
    assert np.isfinite(twist).all()
    assert np.all(np.linalg.eigvalsh(twist) > 0)  # positive definite
    assert np.ptp(twist[:, 2, 2]) > 0  # per step, not a constant floor
    assert not np.allclose(twist, np.array([e.twist_cov for e in plain.estimates]))
    pos_var = [e.pose_cov[2, 2] for e in cal.estimates]
    assert pos_var == sorted(pos_var)  # the position grows less certain along the drive
    assert set(cal.consistency) == {'step', 'position', 'rotation'}
    assert cal.consistency['position'].n == len(cal.estimates)
    assert any('position: NEES mean' in line for line in cal.lines())


def test_calibrated_model_publishes_weights_relative_to_its_held_out_mean(
    tiny_model, calibrated_model, synth_bag, tmp_path
):
    from xirvio_ros.core.names import WEIGHTS_TOPIC
    from xirvio_ros.core.uncertainty import Calibration
    from xirvio_ros.modelfile.load import load_exported

    plain = replay(synth_bag, tiny_model, seed=0, progress=False)
    cal = replay(synth_bag, calibrated_model, tmp_path / 'out', seed=0, progress=False)
    meta = load_exported(calibrated_model)[1]
    ref = Calibration.from_meta(meta['uncertainty']).weights_reference
    assert not np.allclose(ref, 1.0)  # the check below tells a division from none
    for a, b in zip(plain.estimates, cal.estimates, strict=True):
        np.testing.assert_allclose(a.weights, a.weights_raw)  # no calibration: as the network
        np.testing.assert_allclose(b.weights_raw, a.weights_raw, atol=1e-6)  # the same network
        np.testing.assert_allclose(b.weights, b.weights_raw / ref, rtol=1e-12)
    # the bag's /xirvio/policy_weights carries the published (relative) weights
    msgs = read_topics(tmp_path / 'out', [WEIGHTS_TOPIC])[WEIGHTS_TOPIC]
    got = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in msgs])
    np.testing.assert_allclose(got, [e.weights for e in cal.estimates], rtol=1e-12)


def _bag_k(bag: Path) -> tuple[float, float, float, float]:
    info = read_topics(bag, [INFO])[INFO][0][1]
    return info.k[0], info.k[4], info.k[2], info.k[5]


def test_intrinsics_option_gives_the_camera_info_estimates(tiny_model, synth_bag, original):
    """The camera warp is the same whether the bag's CameraInfo or the option gives K."""
    given = replay(synth_bag, tiny_model, intrinsics=_bag_k(synth_bag), progress=False)
    assert len(given.estimates) == len(original.estimates) > 0
    for a, b in zip(given.estimates, original.estimates, strict=True):
        assert np.abs(a.pose - b.pose).max() < 1e-6  # the issue's 1e-6 m: float noise only
    assert original.stats.view_coverage > 0.95
    assert 'warped into the model' in '\n'.join(original.lines())


def test_a_wrong_k_changes_the_estimates(tiny_model, synth_bag, original):
    fx, fy, cx, cy = _bag_k(synth_bag)
    wide = replay(synth_bag, tiny_model, intrinsics=(2 * fx, 2 * fy, cx, cy), progress=False)
    assert np.abs(wide.estimates[-1].pose - original.estimates[-1].pose).max() > 1e-4
    assert wide.stats.view_coverage < 0.5  # twice the focal length: narrower than the view


def test_a_bag_without_intrinsics_is_one_error_naming_both_options(
    tiny_model, synth_bag, tmp_path
):
    bag = _rewrite(synth_bag, tmp_path / 'noinfo', drop=(INFO,))
    with pytest.raises(XirvioError, match='--camera-info-topic TOPIC or --intrinsics'):
        replay(bag, tiny_model, progress=False)
    assert main(['replay', str(bag), '--model', str(tiny_model), '--quiet']) == 1


def test_camera_info_elsewhere_is_named_by_its_option(tiny_model, synth_bag, tmp_path, original):
    bag = _rewrite(synth_bag, tmp_path / 'moved', {INFO: '/calib/left'})
    with pytest.raises(XirvioError, match='CameraInfo topics: /calib/left'):
        replay(bag, tiny_model, progress=False)
    moved = replay(bag, tiny_model, camera_info_topic='/calib/left', progress=False)
    # Two replays of one bag differ by float noise over 300 frames (2.7e-8 m in a fresh clone).
    assert np.abs(moved.estimates[-1].pose - original.estimates[-1].pose).max() < 1e-6


def test_a_camera_info_that_is_no_pinhole_is_one_error(tiny_model, synth_bag, tmp_path):
    k = [100.0, 3.0, 60.0, 0.0, 100.0, 30.0, 0.0, 0.0, 1.0]  # skewed
    bag = _rewrite(synth_bag, tmp_path / 'skew', info_k=k)
    with pytest.raises(XirvioError, match=f'{INFO} at stamp .* is not a pinhole matrix'):
        replay(bag, tiny_model, progress=False)


def test_a_model_before_the_canonical_camera_needs_no_intrinsics(synth_bag, tmp_path):
    """The shipped model of before the camera (no metadata camera) replays a bag without any."""
    from xirvio_ros.core.shipped import default_model_path
    from xirvio_ros.runtime.engine import Engine

    if Engine(default_model_path(), warmup=False).view is not None:
        pytest.skip('the shipped model has a canonical camera now')
    bag = _rewrite(synth_bag, tmp_path / 'noinfo', drop=(INFO,))
    summary = replay(bag, default_model_path(), progress=False)
    assert summary.estimates and summary.stats.camera == ''


def test_adaptive_iterations_stop_sooner_and_the_summary_says_how_many(
    tiny_model, synth_bag, original, capsys, tmp_path
):
    from xirvio_ros.core.options import Adaptive

    # No rise beats a threshold of 1000: every window stops after 1 + patience iterations.
    quick = replay(synth_bag, tiny_model, progress=False, adaptive=Adaptive(1000.0, 1))
    assert {e.iterations for e in quick.estimates} == {2}
    assert {e.iterations for e in original.estimates} == {4}  # fixed: as trained
    assert 'iterations: adaptive (threshold 1000, patience 1), cap 4; 2.00 a window' in (
        quick.iterations_line()
    )
    assert 'iterations: fixed, cap 4; 4.00 a window' in '\n'.join(original.lines())
    # A patience of the cap never stops early: the fixed run's poses.
    whole = replay(synth_bag, tiny_model, progress=False, adaptive=Adaptive(0.0, 4))
    np.testing.assert_allclose(whole.estimates[-1].pose, original.estimates[-1].pose, atol=1e-6)
    assert main([
        'replay', str(synth_bag), '--model', str(tiny_model), '--quiet', '--plots',
        str(tmp_path / 'plots'),
        '--adaptive', '--adaptive-threshold', '1000', '--adaptive-patience', '1',
    ]) == 0  # fmt: skip
    assert 'iterations: adaptive (threshold 1000, patience 1), cap 4; 2.00' in (
        capsys.readouterr().out
    )
