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

import cv2
import numpy as np
import pytest
from xirvio_ros.core.geometry import se3_inverse
from xirvio_ros.synth.render import kitti_like_camera, Renderer
from xirvio_ros.synth.trajectory import procedural_trajectory
from xirvio_ros.synth.world import build_world, CAMERA_HEIGHT_M, ROAD_CLEARANCE_M


@pytest.fixture(scope='module')
def scene():
    traj = procedural_trajectory(60, seed=3)
    world = build_world(traj.poses_w_cam[:, :3, 3], seed=3)
    return traj, world, Renderer(world, kitti_like_camera(256, 512))


def exact_flow(k, depth_a, pose_a, pose_b, depth_b):
    """Flow from frame a to b from a's depth and the relative pose; mask of visible pixels."""
    h, w = depth_a.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rel = se3_inverse(pose_b) @ pose_a  # maps camera-a points into camera b
    finite = np.isfinite(depth_a)
    z = np.where(finite, depth_a, 1.0)
    pts = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=-1)
    # Points at infinity (sky) only rotate.
    moved = pts @ rel[:3, :3].T + rel[:3, 3] * finite[..., None]
    u2 = k[0, 0] * moved[..., 0] / moved[..., 2] + k[0, 2]
    v2 = k[1, 1] * moved[..., 1] / moved[..., 2] + k[1, 2]
    inside = (moved[..., 2] > 0) & (u2 >= 0) & (u2 <= w - 1) & (v2 >= 0) & (v2 <= h - 1)
    seen = cv2.remap(depth_b, u2.astype(np.float32), v2.astype(np.float32), cv2.INTER_NEAREST)
    visible = inside & (~finite | (np.abs(seen - moved[..., 2]) < 0.05 * moved[..., 2] + 0.1))
    return np.stack([u2 - u, v2 - v], axis=-1), visible


@pytest.mark.parametrize('frame', [8, 25, 45])
def test_dis_flow_matches_exact_flow(scene, frame):
    traj, _, renderer = scene
    pose_a, pose_b = traj.frame_poses[frame], traj.frame_poses[frame + 1]
    rgb_a, depth_a = renderer.render(pose_a)
    rgb_b, depth_b = renderer.render(pose_b)
    gray_a = cv2.cvtColor(rgb_a, cv2.COLOR_RGB2GRAY)
    gray_b = cv2.cvtColor(rgb_b, cv2.COLOR_RGB2GRAY)
    flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(gray_a, gray_b, None)
    expected, visible = exact_flow(renderer.camera.k, depth_a, pose_a, pose_b, depth_b)
    grad = np.hypot(cv2.Sobel(gray_a, cv2.CV_32F, 1, 0), cv2.Sobel(gray_a, cv2.CV_32F, 0, 1))
    textured = visible & (grad > 20)
    assert textured.mean() > 0.15
    moving = np.linalg.norm(expected, axis=-1)[textured]
    assert np.median(moving) > 1.0, 'the pair must move for the test to mean anything'
    epe = np.linalg.norm(flow - expected, axis=-1)[textured]
    assert np.median(epe) < 1.0


def test_world_is_static_and_deterministic(scene):
    traj, _, renderer = scene
    a = renderer.render(traj.frame_poses[10])
    b = renderer.render(traj.frame_poses[10])
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    other = Renderer(build_world(traj.poses_w_cam[:, :3, 3], seed=3), renderer.camera)
    assert np.array_equal(other.render(traj.frame_poses[10])[0], a[0])


def test_depth_layout_ground_and_sky(scene):
    traj, world, renderer = scene
    rgb, depth = renderer.render(traj.frame_poses[0])
    assert rgb.shape == (256, 512, 3) and rgb.dtype == np.uint8 and depth.dtype == np.float32
    assert np.isinf(depth[0]).mean() > 0.5  # top row: mostly sky
    assert np.all(np.isfinite(depth[-1]))  # bottom row: ground
    # The bottom centre pixel looks at the ground 1.65 m below a level camera.
    k = renderer.camera.k
    y_n = (255 - k[1, 2]) / k[1, 1]
    assert depth[-1, 256] * y_n == pytest.approx(CAMERA_HEIGHT_M, abs=0.15)


def test_ground_follows_path_and_walls_clear_it(scene):
    traj, world, _ = scene
    pos = traj.frame_poses[:, :3, 3]
    height = world.ground_at(pos[:, 0], pos[:, 2]) - pos[:, 1]
    assert np.allclose(height, CAMERA_HEIGHT_M, atol=0.1)
    assert world.walls.count >= 6  # at least two buildings of three walls
    samples = np.linspace(0, 1, 20)[:, None, None]
    pts = world.walls.p0_xz[None] + samples * (world.walls.p1_xz - world.walls.p0_xz)[None]
    dist = np.linalg.norm(pts.reshape(-1, 1, 2) - pos[None, :, [0, 2]], axis=-1)
    assert dist.min() >= ROAD_CLEARANCE_M - 0.5
    assert np.all(world.walls.top_y < world.walls.base_y - 4.0)  # at least 5 m tall
