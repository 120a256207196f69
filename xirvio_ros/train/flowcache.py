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
Flow cache: the frozen flow backend runs once per (sequence, backend, settings, resolution).

A cache entry is ``KEY.npy``: float16 ``[N-1, 2, h, w]``, the flow between consecutive frames in
pixels of the model's ``image_hw``, and ``KEY.json`` describing it. ``KEY`` is a hash of the
image folder, a fingerprint of its files (count, total size, newest mtime), the backend and its
settings, and both resolutions; a changed sequence gets a new entry. Entries are written to a
temporary name and renamed, so an interrupted run leaves no half entry.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import hashlib
import json
import os
from pathlib import Path
from threading import local
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm
from xirvio_ros.dis_flow import DisFlow
from xirvio_ros.errors import XirvioError


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/xirvio/flows`` (``~/.cache/xirvio/flows``)."""
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'xirvio' / 'flows'


@dataclass(frozen=True)
class FlowSettings:
    """What a cached flow depends on besides the images."""

    backend: str = 'dis'
    preset: str = 'medium'
    out_hw: tuple[int, int] = (64, 128)
    image_hw: tuple[int, int] = (256, 512)

    def describe(self) -> dict[str, object]:
        """Plain-type description (the model's ``flow_backend`` metadata)."""
        return {
            'name': self.backend,
            'preset': self.preset,
            'out_hw': list(self.out_hw),
            'image_hw': list(self.image_hw),
        }


def _fingerprint(paths: list[Path]) -> dict[str, object]:
    stats = [p.stat() for p in paths]
    return {
        'folder': str(paths[0].parent.resolve()),
        'count': len(paths),
        'bytes': int(sum(s.st_size for s in stats)),
        'newest_mtime_ns': int(max(s.st_mtime_ns for s in stats)),
    }


def check_image(
    path: Path, img: NDArray[Any] | None, like: tuple[Path, tuple[int, int]] | None = None
) -> None:
    """
    Refuse an image that is unreadable, not 8-bit, or of another size than the sequence's.

    Parameters
    ----------
    path
        The file ``img`` was decoded from (named in the error).
    img
        What ``cv2.imread`` returned (None: not decoded).
    like
        The sequence's first image and its ``(height, width)``, which every image must have.

    Raises
    ------
    XirvioError
        ``PATH: ...`` saying what was found and what was expected.

    """
    if img is None:
        raise XirvioError(f'{path}: not a readable image (corrupt or truncated file?)')
    if img.dtype != np.uint8:
        bits = 8 * img.dtype.itemsize
        raise XirvioError(
            f'{path}: {bits}-bit {img.dtype} pixels; training and evaluation read 8-bit images '
            '(KITTI PNGs are 8-bit): convert it to 8 bits'
        )
    if img.ndim == 3 and img.shape[2] not in (3, 4):
        raise XirvioError(
            f'{path}: {img.shape[2]} channels; expected a gray, colour or colour + alpha image'
        )
    if like is not None and tuple(img.shape[:2]) != like[1]:
        raise XirvioError(
            f'{path}: {img.shape[1]}x{img.shape[0]} pixels, but {like[0].name} (the first '
            f'image of the sequence) has {like[1][1]}x{like[1][0]}; every image of a sequence '
            'must have the same size'
        )


def _read(path: Path, like: tuple[Path, tuple[int, int]] | None = None) -> NDArray[np.uint8]:
    """Gray ``[H, W]`` exactly as the runtime makes it from an rgb8 message (cvtColor)."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    check_image(path, img, like)
    assert img is not None
    return img if img.ndim == 2 else cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2GRAY)


def _first_size(path: Path) -> tuple[Path, tuple[int, int]]:
    """Return ``path`` and its ``(height, width)`` (checked): what a sequence's images share."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    check_image(path, img)
    assert img is not None
    return path, (int(img.shape[0]), int(img.shape[1]))


def _dis_flows(paths: list[Path], settings: FlowSettings, progress: bool) -> NDArray[np.float16]:
    state = local()
    like = _first_size(paths[0])

    def pair(i: int) -> NDArray[np.float16]:
        if not hasattr(state, 'dis'):
            state.dis = DisFlow(settings.preset)
        a, b = _read(paths[i], like), _read(paths[i + 1], like)
        return state.dis(a, b, settings.out_hw, settings.image_hw).astype(np.float16)

    out = np.empty((len(paths) - 1, 2, *settings.out_hw), dtype=np.float16)
    with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        bar = tqdm(
            pool.map(pair, range(len(paths) - 1)),
            total=len(paths) - 1,
            desc=f'flow {paths[0].parent.parent.name}',
            unit='pair',
            disable=not progress,
            leave=False,
        )
        for i, flow in enumerate(bar):
            out[i] = flow
    return out


def raft_flows(
    paths: list[Path], settings: FlowSettings, progress: bool, raft: Any = None
) -> NDArray[np.float16]:
    """
    Return RAFT-S flows ``[N-1, 2, h, w]`` between consecutive ``paths`` (not cached).

    ``raft`` is the backend (torchvision's weights when None); the full-size flow is shrunk
    with the model's ``resize_flow``, as the runtime does.
    """
    import torch
    from xirvio_ros.model.config import preset
    from xirvio_ros.model.encoders import RaftBackend, resize_flow

    if raft is None:
        cfg = preset('tiny').with_(flow_backend='raft_small', image_hw=settings.image_hw)
        raft = RaftBackend(cfg)
    out = np.empty((len(paths) - 1, 2, *settings.out_hw), dtype=np.float16)

    like = _first_size(paths[0])

    def rgb(p: Path) -> torch.Tensor:
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)  # unchanged: to check its bit depth
        check_image(p, img, like)
        assert img is not None
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img[..., :3]
        return torch.from_numpy(cv2.cvtColor(img, cv2.COLOR_BGR2RGB)).permute(2, 0, 1)[None]

    prev = rgb(paths[0])
    for i in tqdm(range(len(paths) - 1), desc='flow raft_small', disable=not progress):
        cur = rgb(paths[i + 1])
        with torch.no_grad():
            flow = raft(prev, cur)
            flow = resize_flow(flow, settings.out_hw[0], settings.out_hw[1])
        out[i] = flow[0].numpy().astype(np.float16)
        prev = cur
    return out


def cached_flows(
    paths: list[Path],
    settings: FlowSettings,
    cache_dir: Path | None = None,
    progress: bool = True,
) -> NDArray[np.float16]:
    """Flows ``[N-1, 2, h, w]`` between consecutive ``paths``, from the cache or computed."""
    if len(paths) < 2:
        where = f'{paths[0].parent}: ' if paths else ''
        raise XirvioError(f'{where}{len(paths)} image(s); flow needs at least two images')
    folder = cache_dir or default_cache_dir()
    key_doc = {'images': _fingerprint(paths), 'flow': settings.describe(), 'format': 2}
    key = hashlib.sha1(json.dumps(key_doc, sort_keys=True).encode()).hexdigest()[:20]
    npy = folder / f'{key}.npy'
    if npy.is_file():
        return np.load(npy, mmap_mode='r')
    if settings.backend == 'dis':
        flows = _dis_flows(paths, settings, progress)
    elif settings.backend == 'raft_small':
        flows = raft_flows(paths, settings, progress)
    else:
        raise XirvioError(f'flow backend {settings.backend!r}: expected dis or raft_small')
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f'.{key}.{os.getpid()}.tmp.npy'
    np.save(tmp, flows)
    (folder / f'{key}.json').write_text(json.dumps(key_doc, indent=1, sort_keys=True))
    tmp.replace(npy)
    return np.load(npy, mmap_mode='r')
