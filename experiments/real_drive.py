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

"""
Yaw change and path length of a model on a real KITTI raw drive, against the OXTS truth.

The real-image check in README.md: ``xirvio kitti2bag DRIVE -o BAG`` once, then this replays BAG
through the runtime (``xirvio replay``'s function, seed 0), prints the replay's summary, and
compares the estimates (``/xirvio/odom``, base_link in odom) with the ground truth
(``/kitti/ground_truth/odom``) at the nearest stamps, both started at the first estimate: the
yaw change (about z, REP-103), the path length and the end-point error.

    python experiments/real_drive.py runs/real_bag --model models/xirvio_synth.ts
"""

import argparse
from pathlib import Path
import shutil
import tempfile

import numpy as np
from xirvio_ros.bag.reader import read_topics
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.core.names import ODOM_TOPIC


TRUTH = '/kitti/ground_truth/odom'


def _track(msgs: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps [N] ns, positions [N, 3] and yaws [N] rad of odometry messages."""
    t = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs])
    p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                  for _, m in msgs])  # fmt: skip
    q = [m.pose.pose.orientation for _, m in msgs]
    yaw = np.array([np.arctan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y**2 + o.z**2)) for o in q])
    return t, p, np.unwrap(yaw)


def drive_figures(bag: Path, model: Path, verbose: bool = False) -> dict[str, float]:
    """Replay ``bag`` through ``model`` (seed 0); path, yaw and end point against the truth."""
    work = Path(tempfile.mkdtemp())
    try:
        summary = replay(bag, model, work / 'out', seed=0, progress=False)
        if verbose:
            print('\n'.join(summary.lines()))
        est = _track(read_topics(work / 'out', [ODOM_TOPIC])[ODOM_TOPIC])
        truth = _track(read_topics(bag, [TRUTH])[TRUTH])
    finally:
        shutil.rmtree(work)
    idx = np.abs(truth[0][None, :] - est[0][:, None]).argmin(axis=1)  # nearest truth stamp
    gt_p, gt_yaw = truth[1][idx], truth[2][idx]

    # End point in the first estimate's frame for both (rotated by their own first yaw).
    ends = []
    for p, yaw in ((est[1], est[2]), (gt_p, gt_yaw)):
        c, s = np.cos(-yaw[0]), np.sin(-yaw[0])
        d = p[-1] - p[0]
        ends.append(np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]]))
    return {
        'estimates': float(len(est[0])),
        'truth_stamps': float(len(truth[0])),
        'yaw_deg': float(np.degrees(est[2][-1] - est[2][0])),
        'truth_yaw_deg': float(np.degrees(gt_yaw[-1] - gt_yaw[0])),
        'path_m': path_length_m(est[1]),
        'truth_path_m': path_length_m(gt_p),
        'end_error_m': float(np.linalg.norm(ends[0] - ends[1])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('bag', type=Path)
    parser.add_argument('--model', type=Path, default=Path('models/xirvio_synth.ts'))
    args = parser.parse_args()
    f = drive_figures(args.bag, args.model, verbose=True)
    n, stamps = f['estimates'], f['truth_stamps']
    print(f'{n:.0f} estimates against the nearest of {stamps:.0f} truth stamps:')
    print(f'  yaw change {f["yaw_deg"]:.2f} deg, truth {f["truth_yaw_deg"]:.2f} deg')
    print(f'  path length {f["path_m"]:.2f} m, truth {f["truth_path_m"]:.2f} m')
    print(f'  end-point error {f["end_error_m"]:.2f} m')


if __name__ == '__main__':
    main()
