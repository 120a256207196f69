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
Several training processes (``torchrun``): the rank, the world, and the explicit all-reduces.

Every rank holds the whole model and takes its share of each global batch; gradients are
averaged across ranks after each backward pass. That is the all-reduce DistributedDataParallel
performs, done here by hand because the critic's gradient penalty needs a double backward over
several critic passes, which DDP's reducer does not support. Backend gloo on CPU, nccl on GPU.
With one process every function here is a no-op.
"""

from __future__ import annotations

import os

import torch
import torch.distributed as dist


def world() -> tuple[int, int]:
    """Return ``(rank, world size)``; ``(0, 1)`` outside a process group."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def init_distributed() -> None:
    """Join the process group that ``torchrun`` describes (``WORLD_SIZE`` > 1), once."""
    if int(os.environ.get('WORLD_SIZE', '1')) > 1 and not dist.is_initialized():
        dist.init_process_group('nccl' if torch.cuda.is_available() else 'gloo')


def local_rank() -> int:
    """Return this process's index on its machine (``LOCAL_RANK``; 0 alone)."""
    return int(os.environ.get('LOCAL_RANK', '0'))


def broadcast_parameters(model: torch.nn.Module) -> None:
    """Give every rank rank 0's parameters."""
    if world()[1] > 1:
        for p in model.parameters():
            dist.broadcast(p.data, 0)


def average_grads(params: list[torch.nn.Parameter]) -> None:
    """Replace each gradient by its mean over the ranks."""
    _, size = world()
    if size == 1:
        return
    for p in params:
        if p.grad is not None:
            dist.all_reduce(p.grad, op=dist.ReduceOp.SUM)
            p.grad /= size


def average_terms(terms: dict[str, torch.Tensor]) -> dict[str, float]:
    """Return scalar ``terms`` as floats, averaged over the ranks (for the logs)."""
    values = torch.stack([v.detach().float() for v in terms.values()])
    _, size = world()
    if size > 1:
        dist.all_reduce(values)
        values /= size
    return dict(zip(terms, values.tolist(), strict=True))
