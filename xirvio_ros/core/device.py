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
The compute device, one helper shared by training and the runtime.

It lives below both (it imports only torch and the project's error type), so that neither
``train`` nor ``runtime`` has to import the other for it.
"""

import torch
from xirvio_ros.core.errors import XirvioError


def pick_device(name: str, index: int = 0) -> torch.device:
    """
    Return the device ``name`` asks for: ``auto`` (CUDA when available), ``cpu`` or ``cuda``.

    Parameters
    ----------
    name
        ``auto``, ``cpu`` or ``cuda``.
    index
        The GPU to use when CUDA is chosen.

    Raises
    ------
    XirvioError
        For another name, or ``cuda`` on a machine without CUDA.

    """
    if name not in ('auto', 'cpu', 'cuda'):
        raise XirvioError(f'device {name!r}: expected auto, cpu or cuda')
    if name == 'cpu' or (name == 'auto' and not torch.cuda.is_available()):
        return torch.device('cpu')
    if not torch.cuda.is_available():
        raise XirvioError('device cuda: no CUDA device is available; use auto or cpu')
    return torch.device('cuda', index)
