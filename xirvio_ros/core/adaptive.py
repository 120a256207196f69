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
The adaptive-iteration stop rule, one copy for every runner of the iterations.

The critic scores the iterations a chunk at a time (:func:`adaptive_chunk_size`: the first
``patience + 1``, then :data:`ADAPTIVE_CHUNK`); :func:`adaptive_scan` applies the rule to a
chunk's scores in order. A row's reference is its first score, and then any score that beats
the reference by more than ``threshold``; the refinement stops after the first iteration at
which, in every row, no score has done so for ``patience`` iterations in a row. The model's
``infer_adaptive`` (TorchScript compiles these functions into the file) and the runtime's
native iterations (:mod:`xirvio_ros.modelfile.native`) both call them.
"""

import torch
from torch import Tensor


#: Adaptive iterations are scored a chunk at a time, one critic call for each: first the
#: ``patience + 1`` iterations before which no stop can come, then this many (the stop is the
#: same as scoring each one; the iterations after it are dropped).
ADAPTIVE_CHUNK = 2


def adaptive_chunk_size(done: int, iterations: int, patience: int, chunk: int) -> int:
    """Return how many iterations to refine before the next critic call (``done`` so far)."""
    size = patience + 1 if done == 0 else chunk
    return min(size, iterations - done)


def adaptive_scan(
    chunk: Tensor, reference: Tensor, since: Tensor, first: bool, threshold: float, patience: int
) -> tuple[int, Tensor, Tensor, bool]:
    """
    Apply the stop rule to a chunk's scores ``[M B, n]`` in order.

    ``first``: the chunk starts the call (its first score is the reference). Returns how many
    of the chunk's iterations are kept, the updated reference and patience counters ``[M B]``
    and whether the refinement stops there.
    """
    for j in range(chunk.shape[1]):
        score = chunk[:, j]  # [M B]
        if first and j == 0:
            reference = score
            continue
        better = score > reference + threshold
        reference = torch.where(better, score, reference)
        since = torch.where(better, torch.zeros_like(since), since + 1)
        if bool((since >= patience).all()):
            return j + 1, reference, since, True
    return chunk.shape[1], reference, since, False
