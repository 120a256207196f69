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
The paper's KITTI split (table I) and the policy that applies it to a data root's sequences.

The paper trains on KITTI 00, 01, 02, 06, 08 and 09 (04, a straight drive, is left out) and
evaluates on 05, 07 and 10. No torch here: the learning benchmark plans its data from it.
"""

from __future__ import annotations


#: The paper's training sequences (04 is never used).
TRAIN_SEQUENCES = ('00', '01', '02', '06', '08', '09')
#: The paper's evaluation sequences.
EVAL_SEQUENCES = ('05', '07', '10')
#: The KITTI odometry sequence names; other names are not subject to the split.
KITTI_NAMES = tuple(f'{i:02d}' for i in range(22))


def training_sequences(names: list[str], chosen: list[str]) -> tuple[list[str], list[str]]:
    """
    Return the sequences to train on, and the notes to print.

    ``chosen`` (``--seqs``) wins when given. Otherwise KITTI odometry names (00-21) follow the
    paper's split: only 00, 01, 02, 06, 08 and 09 (never 04, and not the evaluation sequences
    05, 07 and 10); other names are all kept. A warning names every evaluation sequence that
    is trained on.
    """
    if chosen:
        keep = [n for n in names if n in chosen]
    else:
        keep = [n for n in names if n not in KITTI_NAMES or n in TRAIN_SEQUENCES]
    notes = [
        f'warning: sequence {n} is evaluated in the paper split and is in the training set'
        for n in keep
        if n in EVAL_SEQUENCES
    ]
    dropped = sorted(set(names) - set(keep))
    if dropped and not chosen:
        notes.append(f'paper split: not training on {" ".join(dropped)} (--seqs chooses)')
    return keep, notes
