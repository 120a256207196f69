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
Does the live node keep up? ``vio_node`` with XIRVIO-S over DDS, the demo bag played at 1x.

    .venv/bin/python experiments/perf/live_headroom.py [--bag bags/demo_test] [-p iterations:=16]

The bag is the demo's (``xirvio demo`` stage 2: a 300-frame synthetic drive at 128 x 256,
10 Hz, converted by kitti2bag), written to a temporary folder when ``--bag`` is not given;
the model XIRVIO-S with fresh weights (seed 0), exported (its speed does not depend on its
weights). The node runs as in ``xirvio demo`` (its extrinsic from the bag's metadata, the DDS
settings of ``xirvio_ros.ros.live``), ``xirvio play`` publishes the bag at ``--rate``, and a
recorder keeps ``/xirvio/odom`` and ``/diagnostics``. The report is the node's last
``/diagnostics`` status: dropped frames, skipped inferences, the processing time of a frame
(mean and maximum of the last 50) and the load, processing over the frame interval.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time


def _demo_bag(out: Path) -> Path:
    """Write the demo's test bag (``xirvio_ros.app.demo``: seed 99, 300 frames, 128 x 256)."""
    from xirvio_ros.app.demo import DemoConfig, synth_sequence
    from xirvio_ros.bag.kitti2bag import convert
    from xirvio_ros.kitti.sources import open_source, select_frames

    cfg = DemoConfig()
    root = synth_sequence((out / 'test', cfg.test_frames, 99, cfg.size_hw, 0))
    convert(select_frames(open_source(root), None, None), out / 'demo_test', progress=False)
    return out / 'demo_test'


def _s_model(out: Path) -> Path:
    import torch
    from xirvio_ros.learning.export import export_model
    from xirvio_ros.model.config import preset
    from xirvio_ros.model.xirvio import Xirvio

    torch.manual_seed(0)
    cfg = preset('s')
    export_model(Xirvio(cfg).eval(), cfg, {}, out / 's.ts', raft_weights=None)
    return out / 's.ts'


def main() -> int:
    """Run the node on the bag and print its diagnostics (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bag', type=Path, help='default: the demo bag, made here')
    parser.add_argument('--model', type=Path, help='default: XIRVIO-S, fresh weights')
    parser.add_argument('--rate', default='1.0', help='xirvio play --rate')
    parser.add_argument('-p', dest='params', action='append', default=[], help='node k:=v')
    args = parser.parse_args()
    from xirvio_ros.bag.kitti2bag import EXTRINSIC_KEY
    from xirvio_ros.bag.reader import bag_custom_data
    from xirvio_ros.core.names import KITTI_IMU_TOPIC
    from xirvio_ros.ros.live import dds_environment, image_topic, wait_until_settled
    from xirvio_ros.ros.recorder import Recorder

    with tempfile.TemporaryDirectory() as tmp:
        bag = args.bag or _demo_bag(Path(tmp))
        model = args.model or _s_model(Path(tmp))
        env = dds_environment()
        os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
        bin_dir = Path(sys.executable).parent
        cmd = [str(bin_dir / 'vio_node'), '--ros-args', '-p', f'model_path:={model}', '-p',
               f'extrinsic:={bag_custom_data(bag)[EXTRINSIC_KEY]}', '-r',
               f'image:={image_topic(bag)}', '-r', f'imu:={KITTI_IMU_TOPIC}']  # fmt: skip
        for param in args.params:
            cmd[2:2] = ['-p', param]
        node = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=env)  # fmt: skip
        log: list[str] = []
        threading.Thread(target=lambda: log.extend(node.stdout or []), daemon=True).start()
        topics = {
            '/xirvio/odom': 'nav_msgs/msg/Odometry',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
        }
        try:
            with Recorder(topics) as rec:
                deadline = time.monotonic() + 180
                while rec.matched_publishers('/xirvio/odom') < 1:
                    if time.monotonic() > deadline or node.poll() is not None:
                        raise SystemExit('vio_node did not start: ' + ''.join(log[-5:]))
                    time.sleep(0.1)
                began = time.monotonic()
                play = [str(bin_dir / 'xirvio'), 'play', str(bag), '--quiet', '--rate',
                        args.rate, '--wait-for-subscribers', '2']  # fmt: skip
                subprocess.run(play, check=True, env=env, timeout=600)
                wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=2.0)
                time.sleep(1.5)  # one more /diagnostics with the last frames in it
                seconds = time.monotonic() - began
                odometry, diagnostics = rec.count('/xirvio/odom'), rec.decoded('/diagnostics')
        finally:
            node.send_signal(2)
            node.wait(timeout=30)
        values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
        print(
            f'vio_node {" ".join(args.params) or "(defaults)"} on {bag.name} at {args.rate}x: '
            f'{odometry} estimates in {seconds:.1f} s'
        )
        print(f'  status: {diagnostics[-1].status[0].message}')
        for key in ('image rate [Hz]', 'estimate rate [Hz]', 'dropped frames',
                    'skipped inferences', 'iterations', 'adaptive iterations', 'iterations used',
                    'iterations run by',
                    'latency [ms]', 'flow [ms]', 'warp [ms]', 'inference [ms]',
                    'processing [ms] mean / max',
                    'load (processing / frame interval) mean / max',
                    'frame interval [s]'):  # fmt: skip
            print(f'  {key}: {values.get(key)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
