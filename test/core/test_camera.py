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

"""The canonical camera and the warp that is the only way images reach the flow."""

from dataclasses import replace

import cv2
import numpy as np
import pytest
from xirvio_ros.core.camera import (
    CameraWarp,
    canonical_camera,
    fisheye_image,
    fisheye_radius,
    Intrinsics,
    kitti_camera,
    parse_camera,
    pinhole,
)
from xirvio_ros.core.errors import XirvioError


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, size=(max(h // 8, 2), max(w // 8, 2)), dtype=np.uint8)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)


def test_the_canonical_camera_is_kitti_resized_to_the_model_size():
    cam = canonical_camera((256, 512))
    assert (cam.width, cam.height) == (512, 256)
    assert cam.fx == pytest.approx(718.856 * 512 / 1241) and cam.fy == pytest.approx(
        718.856 * 256 / 376
    )
    hfov, vfov = cam.fov_deg()
    assert hfov == pytest.approx(kitti_camera().fov_deg()[0], abs=1e-6)
    assert vfov == pytest.approx(kitti_camera().fov_deg()[1], abs=1e-6)


def test_kitti_images_reach_the_view_as_a_plain_resize():
    """Today's KITTI input stays what the paper feeds: the image resized to the view."""
    img = _texture(376, 1241)
    warp = CameraWarp(kitti_camera('00'), canonical_camera((128, 256)))
    assert warp.identity and warp.coverage == 1.0
    want = cv2.resize(img, (256, 128), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(warp.warp(img), want)


def test_a_pixel_lands_where_the_view_sees_its_ray():
    """A bright dot seen by a 4:3 camera appears where the canonical camera projects its ray."""
    src = parse_camera('hfov:65', (240, 320))
    view = canonical_camera((128, 256))
    ray = np.array([0.3, -0.1, 1.0])  # a direction inside both fields of view
    u, v = src.fx * ray[0] + src.cx, src.fy * ray[1] + src.cy
    img = np.zeros((240, 320), np.uint8)
    cv2.circle(img, (int(round(u)), int(round(v))), 3, 255, -1)
    out = CameraWarp(src, view).warp(img).astype(float)
    ys, xs = np.nonzero(out > 60)
    got = (np.average(xs, weights=out[ys, xs]), np.average(ys, weights=out[ys, xs]))
    want = (view.fx * ray[0] + view.cx, view.fy * ray[1] + view.cy)
    assert np.hypot(got[0] - want[0], got[1] - want[1]) < 1.0


def test_distortion_is_undistorted_by_the_same_map():
    """An image rendered through a distorted lens warps to the one of a pinhole lens."""
    pin = pinhole((200.0, 200.0, 159.5, 119.5), (240, 320))
    dist = replace(pin, distortion=(-0.25, 0.06, 0.0, 0.0, 0.0))
    clean = _texture(240, 320, seed=3)
    # Render the distorted image: each distorted pixel looks up its undistorted position.
    v, u = np.mgrid[0:240, 0:320].astype(np.float32)
    pts = np.stack([u.ravel(), v.ravel()], axis=-1)[:, None, :]
    und = cv2.undistortPoints(pts, dist.k, np.array(dist.distortion), P=pin.k).reshape(240, 320, 2)
    distorted = cv2.remap(clean, und[..., 0], und[..., 1], cv2.INTER_LINEAR)
    view = replace(pin, fx=180.0, fy=180.0)  # a slightly wider view: the border stays inside
    a = CameraWarp(dist, view).warp(distorted).astype(float)
    b = CameraWarp(pin, view).warp(clean).astype(float)
    inner = (slice(40, 200), slice(50, 270))
    assert np.abs(a[inner] - b[inner]).mean() < 6.0
    # Without undistortion the same image is far off.
    c = CameraWarp(pin, view).warp(distorted).astype(float)
    assert np.abs(c[inner] - b[inner]).mean() > 2 * np.abs(a[inner] - b[inner]).mean()


#: A 320 x 240 fisheye of 120 deg across, k1..k4 as a RealSense T265's.
FISHEYE = Intrinsics(150.0, 150.0, 159.5, 119.5, 320, 240, (-0.0078, 0.045, -0.042, 0.0078), True)


def test_a_fisheye_image_warps_to_the_pinhole_view_of_the_same_scene():
    """A fisheye's image (made from a wide pinhole's) reaches the view as the pinhole's does."""
    wide = pinhole((180.0, 180.0, 339.5, 199.5), (400, 680))
    clean = _texture(400, 680, seed=4)
    seen = fisheye_image(clean, wide, FISHEYE)
    view = canonical_camera((128, 256))
    warp = CameraWarp(FISHEYE, view)
    a = warp.warp(seen).astype(float)
    b = CameraWarp(wide, view).warp(clean).astype(float)
    assert warp.coverage == 1.0 and not warp.identity
    assert np.abs(a - b).mean() < 3.0
    # Read as a pinhole of the same K (its distortion ignored), the view is far off.
    naive = CameraWarp(replace(FISHEYE, distortion=(), fisheye=False), view)
    assert np.abs(naive.warp(seen).astype(float) - b).mean() > 5 * np.abs(a - b).mean()


def test_a_narrow_fisheye_reports_the_share_of_the_view_it_sees():
    """A fisheye narrower than the view: its coverage is that of the lens formula's rays."""
    narrow = replace(FISHEYE, fx=400.0, fy=400.0)  # 46 x 34 deg: narrower than KITTI's 82 deg
    view = canonical_camera((128, 256))
    warp = CameraWarp(narrow, view)
    v, u = np.mgrid[0:128, 0:256]
    x, y = (u - view.cx) / view.fx, (v - view.cy) / view.fy
    r = np.hypot(x, y)
    scale = fisheye_radius(np.arctan(r), narrow.distortion) / np.maximum(r, 1e-12)
    px, py = narrow.fx * x * scale + narrow.cx, narrow.fy * y * scale + narrow.cy
    inside = (px >= -0.5) & (px <= 319.5) & (py >= -0.5) & (py <= 239.5)
    assert 0.3 < warp.coverage < 0.7
    assert warp.coverage == pytest.approx(inside.mean(), abs=0.005)
    out = warp.warp(np.full((240, 320), 200, np.uint8))
    assert (out > 0).mean() == pytest.approx(warp.coverage, abs=0.03)


def test_a_fisheyes_field_of_view_follows_its_lens():
    hfov, vfov = FISHEYE.fov_deg()
    assert hfov == pytest.approx(np.degrees(2 * 160 / 150), abs=4.0)  # r = f theta, nearly
    assert hfov > 120.0 and vfov > 90.0  # a pinhole of this K: 93 x 77 deg
    assert replace(FISHEYE, fisheye=False, distortion=()).fov_deg()[0] < 95.0


@pytest.mark.parametrize(
    ('spec', 'size', 'coverage'),
    [
        ('kitti', (132, 434), (0.99, 1.0)),
        ('square', (128, 256), (0.98, 1.0)),
        ('hfov:65', (192, 256), (0.70, 0.78)),  # narrower than KITTI: black sides
    ],
)
def test_coverage_is_the_share_of_the_view_the_camera_sees(spec, size, coverage):
    warp = CameraWarp(parse_camera(spec, size), canonical_camera((128, 256)))
    assert coverage[0] <= warp.coverage <= coverage[1]
    out = warp.warp(np.full(size, 200, np.uint8))
    assert out.shape == (128, 256)
    seen = (out > 0).mean()
    assert seen == pytest.approx(warp.coverage, abs=0.03)


def test_colour_images_keep_their_channels():
    warp = CameraWarp(parse_camera('hfov:70', (144, 256)), canonical_camera((128, 256)))
    assert warp.warp(np.zeros((144, 256, 3), np.uint8)).shape == (128, 256, 3)


def test_an_image_of_another_size_than_its_camera_is_refused():
    warp = CameraWarp(kitti_camera('00'), canonical_camera((128, 256)))
    with pytest.raises(XirvioError, match='1226x370 pixels.*intrinsics are for 1241x376'):
        warp.warp(np.zeros((370, 1226), np.uint8))


@pytest.mark.parametrize(
    ('cam', 'match'),
    [
        (Intrinsics(0.0, 100.0, 50.0, 50.0, 100, 100), 'focal lengths must be > 0'),
        (Intrinsics(float('nan'), 100.0, 50.0, 50.0, 100, 100), 'must be finite'),
        (Intrinsics(100.0, 100.0, 5000.0, 50.0, 100, 100), 'far outside'),
        (Intrinsics(100.0, 100.0, 50.0, 50.0, 0, 100), 'image size'),
        (Intrinsics(100.0, 100.0, 50.0, 50.0, 100, 100, (0.1, 0.2)), 'distortion coefficients'),
        (replace(FISHEYE, distortion=(0.0,) * 5), '5 distortion coefficients of a fisheye'),
        (replace(FISHEYE, distortion=(0.0, float('inf'), 0.0, 0.0)), 'must be finite'),
    ],
)
def test_intrinsics_that_are_not_a_camera_are_refused(cam, match):
    with pytest.raises(XirvioError, match=match):
        cam.check('camera_info')


def test_describe_round_trips():
    cam = replace(kitti_camera('05'), distortion=(0.1, -0.01, 0.0, 0.0, 0.001))
    assert Intrinsics.from_describe(cam.describe(), 'x') == cam
    assert 'distortion_model' not in cam.describe()  # the metadata of pinhole cameras as before
    assert Intrinsics.from_describe(FISHEYE.describe(), 'x') == FISHEYE
    with pytest.raises(XirvioError, match="distortion_model 'fisheye'"):
        Intrinsics.from_describe({**FISHEYE.describe(), 'distortion_model': 'fisheye'}, 'x')
    with pytest.raises(XirvioError, match='expected'):
        Intrinsics.from_describe({'k': [1, 2]}, 'metadata camera')


@pytest.mark.parametrize('spec', ['kitty', 'hfov:200', '1,2,3', 'hfov:x'])
def test_bad_camera_specs_are_one_line(spec):
    with pytest.raises(XirvioError, match='camera'):
        parse_camera(spec, (128, 256))


def test_kitti_spec_scales_the_sequence_camera_per_axis():
    cam = parse_camera('kitti:05', (130, 429))
    assert cam.fx == pytest.approx(707.0912 * 429 / 1226)
    assert cam.fy == pytest.approx(707.0912 * 130 / 370)
    assert parse_camera('kitti', (256, 512)) == canonical_camera((256, 512))


def test_synth_renders_through_its_camera_and_training_warps_by_its_calib(tmp_path):
    """The K written to calib.txt is the render's; the flow cache warps with it, keyed by it."""
    from xirvio_ros.core.dis_flow import DisFlow
    from xirvio_ros.kitti.odometry import read_odometry_sequence
    from xirvio_ros.learning.flowcache import cached_flows, FlowSettings
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    synthesize(
        SynthConfig(frames=6, height=48, width=64, camera='hfov:65', seed=2), tmp_path / 's',
        progress=False,
    )  # fmt: skip
    seq = read_odometry_sequence(tmp_path / 's', '00')
    k = seq.calib.projections[2][:, :3]
    want = parse_camera('hfov:65', (48, 64))
    np.testing.assert_allclose(k, want.k)
    settings = FlowSettings(out_hw=(16, 32), view_hw=(32, 64))
    camera_k = (want.fx, want.fy, want.cx, want.cy)
    flows = cached_flows(seq.images[2], settings, tmp_path / 'c', False, camera_k)
    warp = CameraWarp(want, canonical_camera((32, 64)))
    gray = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2GRAY) for p in seq.images[2][:2]]
    first = DisFlow()(warp.warp(gray[0]), warp.warp(gray[1]), (16, 32), (256, 512))
    np.testing.assert_allclose(np.asarray(flows[0], np.float32), first, atol=0.05)
    other = (want.fx * 2, want.fy * 2, want.cx, want.cy)
    cached_flows(seq.images[2], settings, tmp_path / 'c', False, other)
    assert len(list((tmp_path / 'c').glob('*.npy'))) == 2  # another camera: another entry
    with pytest.raises(XirvioError, match='intrinsics are needed'):
        cached_flows(seq.images[2], settings, tmp_path / 'c2', False, None)
