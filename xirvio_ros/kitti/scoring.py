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
Scoring KITTI pose files: a results folder against a ground-truth folder (``xirvio eval --gt``).

The files are read by :mod:`xirvio_ros.kitti.poses` (both layouts: 12 numbers a line, or a frame
index and 12 numbers); the figures are :mod:`xirvio_ros.core.metrics`'.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.metrics import evaluate, Metrics, pooled
from xirvio_ros.core.options import check_sequence_names
from xirvio_ros.kitti.poses import read_poses


Array = NDArray[np.float64]
#: The fewest poses a ground-truth or result file may hold: one motion needs two.
MIN_POSES = 2


def aligned_result(gt_path: Path, result_path: Path) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Ground truth, the result on the ground truth's frames, and which frames have a result."""
    gt = read_poses(gt_path)
    if gt.indexed:
        raise XirvioError(f'{gt_path}: ground truth needs one pose per frame (12 numbers a line)')
    res = read_poses(result_path)
    n = gt.poses_w_cam.shape[0]
    for path, count in ((gt_path, n), (result_path, res.frame_index.size)):
        if count < MIN_POSES:
            raise XirvioError(
                f'{path}: {count} pose(s); scoring needs at least {MIN_POSES} (a motion between '
                'two frames)'
            )
    if res.frame_index.size and int(res.frame_index.max()) >= n:
        raise XirvioError(
            f'{result_path}: frame {int(res.frame_index.max())} is beyond the {n} frames of '
            f'{gt_path}'
        )
    if not res.indexed and res.frame_index.size != n:
        raise XirvioError(
            f'{result_path}: {res.frame_index.size} poses for {n} frames of {gt_path}'
        )
    est = np.tile(np.eye(4), (n, 1, 1))
    est[res.frame_index] = res.poses_w_cam
    ok = np.zeros(n, dtype=bool)
    ok[res.frame_index] = True
    return gt.poses_w_cam, est, ok


def score_files(gt_dir: Path, results_dir: Path, seqs: list[str]) -> dict[str, Metrics]:
    """
    Metrics of ``results_dir/XX.txt`` against ``gt_dir/XX.txt`` per sequence, and pooled.

    Raises
    ------
    XirvioError
        On a name of ``seqs`` that is a path (``../gt/00``): no file outside the folders is read.

    """
    check_sequence_names(seqs)
    out: dict[str, Metrics] = {}
    triples = []
    for seq in seqs:
        triple = aligned_result(gt_dir / f'{seq}.txt', results_dir / f'{seq}.txt')
        triples.append(triple)
        out[seq] = evaluate(*triple)
    if len(seqs) > 1:
        out['all'] = pooled(triples)
    return out
