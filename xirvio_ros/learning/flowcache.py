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
pixels of the model's ``image_hw``, and ``KEY.json`` describing it. With a canonical view
(``view_hw``), every image is first warped from its camera (the sequence's ``calib.txt``) into
the canonical camera (:class:`xirvio_ros.core.camera.CameraWarp`), as the runtime does. ``KEY`` is
a hash of the image folder, a fingerprint of its files (count, total size, newest mtime), the
backend and its settings, the resolutions and the camera; a changed sequence gets a new entry.
Entries are written to a temporary name and renamed, so an interrupted run leaves no half entry.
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
from xirvio_ros.core.camera import CameraWarp, canonical_camera, pinhole
from xirvio_ros.core.dis_flow import DisFlow
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import write_bytes_atomic
from xirvio_ros.files.images import read_image_file
from xirvio_ros.files.text import write_failure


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
    view_hw: tuple[int, int] | None = None  # the canonical view; None: images as they come

    @staticmethod
    def of_model(cfg: dict[str, Any], preset: str) -> FlowSettings:
        """Return the settings a model of config ``cfg`` (plain types) was trained with."""
        view = tuple(cfg.get('view_hw') or (0, 0))
        return FlowSettings(
            cfg['flow_backend'],
            preset,
            tuple(cfg['flow_input_hw']),  # type: ignore[arg-type]
            tuple(cfg.get('image_hw', (256, 512))),  # type: ignore[arg-type]
            None if view == (0, 0) else view,  # type: ignore[arg-type]
        )

    def warp(
        self, camera_k: tuple[float, ...] | None, size_hw: tuple[int, int], where: str
    ) -> CameraWarp | None:
        """
        Return the warp into the canonical view (None: these settings have none).

        ``camera_k``: ``(fx, fy, cx, cy)`` of the images, which are ``size_hw``.
        """
        if self.view_hw is None:
            return None
        if camera_k is None or len(camera_k) != 4:
            raise XirvioError(
                f"{where}: the images' camera intrinsics are needed to warp them into the "
                'canonical camera (calib.txt P0/P2 of the sequence)'
            )
        cam = pinhole((camera_k[0], camera_k[1], camera_k[2], camera_k[3]), size_hw)
        return CameraWarp(cam.check(where), canonical_camera(self.view_hw))

    def describe(self) -> dict[str, object]:
        """Plain-type description (the model's ``flow_backend`` metadata)."""
        return {
            'name': self.backend,
            'preset': self.preset,
            'out_hw': list(self.out_hw),
            'image_hw': list(self.image_hw),
            **({'view_hw': list(self.view_hw)} if self.view_hw is not None else {}),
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
        What :func:`~xirvio_ros.files.images.read_image_file` returned (None: not decoded).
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
    img = read_image_file(path)
    check_image(path, img, like)
    assert img is not None
    return img if img.ndim == 2 else cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2GRAY)


def _first_size(path: Path) -> tuple[Path, tuple[int, int]]:
    """Return ``path`` and its ``(height, width)`` (checked): what a sequence's images share."""
    img = read_image_file(path)
    check_image(path, img)
    assert img is not None
    return path, (int(img.shape[0]), int(img.shape[1]))


def _dis_flows(
    paths: list[Path], settings: FlowSettings, progress: bool, camera_k: tuple[float, ...] | None
) -> NDArray[np.float16]:
    state = local()
    like = _first_size(paths[0])
    warp = settings.warp(camera_k, like[1], str(paths[0].parent))

    def read(path: Path) -> NDArray[np.uint8]:
        img = _read(path, like)
        return img if warp is None else warp.warp(img)

    def pair(i: int) -> NDArray[np.float16]:
        if not hasattr(state, 'dis'):
            state.dis = DisFlow(settings.preset)
        a, b = read(paths[i]), read(paths[i + 1])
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
    paths: list[Path],
    settings: FlowSettings,
    progress: bool,
    raft: Any = None,
    camera_k: tuple[float, ...] | None = None,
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
    warp = settings.warp(camera_k, like[1], str(paths[0].parent))

    def rgb(p: Path) -> torch.Tensor:
        img = read_image_file(p)  # unchanged: to check its bit depth
        check_image(p, img, like)
        assert img is not None
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img[..., :3]
        img = img if warp is None else warp.warp(img)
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
    camera_k: tuple[float, ...] | None = None,
) -> NDArray[np.float16]:
    """
    Flows ``[N-1, 2, h, w]`` between consecutive ``paths``, from the cache or computed.

    ``camera_k``: the images' ``(fx, fy, cx, cy)``, for the warp into the canonical view when
    ``settings`` has one.
    """
    if len(paths) < 2:
        where = f'{paths[0].parent}: ' if paths else ''
        raise XirvioError(f'{where}{len(paths)} image(s); flow needs at least two images')
    folder = cache_dir or default_cache_dir()
    key_doc: dict[str, Any] = {
        'images': _fingerprint(paths),
        'flow': settings.describe(),
        'format': 2,
    }
    if settings.view_hw is not None and camera_k is not None:
        key_doc['camera_k'] = [float(v) for v in camera_k]
    key = hashlib.sha1(json.dumps(key_doc, sort_keys=True).encode()).hexdigest()[:20]
    npy = folder / f'{key}.npy'
    if npy.is_file():
        return np.load(npy, mmap_mode='r')
    if settings.backend == 'dis':
        flows = _dis_flows(paths, settings, progress, camera_k)
    elif settings.backend == 'raft_small':
        flows = raft_flows(paths, settings, progress, camera_k=camera_k)
    else:
        raise XirvioError(f'flow backend {settings.backend!r}: expected dis or raft_small')
    tmp = folder / f'.{key}.{os.getpid()}.tmp.npy'
    try:
        folder.mkdir(parents=True, exist_ok=True)
        np.save(tmp, flows)
        doc = json.dumps(key_doc, indent=1, sort_keys=True) + '\n'
        write_bytes_atomic(folder / f'{key}.json', doc.encode())
        tmp.replace(npy)
    except OSError as exc:  # a full disk, a read-only cache: one line, no partial entry left
        tmp.unlink(missing_ok=True)
        raise XirvioError(
            f'flow cache {folder}: not written ({write_failure(folder, exc)}); nothing was left; '
            'free some space or pass another --cache'
        ) from exc
    return np.load(npy, mmap_mode='r')
