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
TorchScript export: one ``.ts`` file the node loads with ``torch.jit.load`` and nothing else.

The file holds the scripted network and an extra file ``xirvio.json`` (the metadata contract of
DESIGN.md). Exported methods:

- ``encode_flow(flow [B, 2, H, W]) -> [B, N_C]``: visual encoding of a flow field (pixels at
  ``image_size``); the ``dis`` backend computes the flow outside the model.
- ``encode_pair(img0, img1) -> (flow [B, 2, H, W], encoding [B, N_C])``: uint8 RGB
  ``[B, 3, H, W]`` in, RAFT-S inside (``raft_small`` models only; ``dis`` models raise).
- ``infer(visual [B, S, N_C], imu [B, S, K, 6], iterations, samples)`` -> pose ``[B, S, 6]``,
  covariance ``[B, S, 6, 6]``, weights ``[B, C, S]``, critic scores ``[B, I]``, selected ``[B]``.
- ``infer_adaptive(visual, imu, iterations, samples, threshold, patience)``: ``infer``'s
  outputs, the refinement stopped once the critic's best score has not risen by more than
  ``threshold`` for ``patience`` iterations (at most ``iterations``; scores ``[B, I_run]``).
  Files exported before it have only ``infer``; the runtime then runs fixed iterations.

:func:`load_exported` checks the metadata against what the caller needs and refuses a mismatch
with a message that names it.
"""

import io
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn, Tensor
from xirvio_ros import __version__
from xirvio_ros.core.camera import canonical_camera, CANONICAL_SOURCE
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import path_identity, write_bytes_atomic
from xirvio_ros.files.checks import check_not_input, check_output
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.critic import CriticContext
from xirvio_ros.model.encoders import RaftBackend
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.load import (
    DEFAULT_FRAME_INTERVAL_S,
    FORMAT_VERSION,
    IMU_CONVENTION,
    METADATA_NAME,
    smoke_test,
)


class _NoFlowBackend(nn.Module):
    """Stands in for RAFT in ``dis`` models, whose flow is computed outside the network."""

    def forward(self, img0: Tensor, img1: Tensor) -> Tensor:
        """Refuse: a ``dis`` model has no image-to-flow path."""
        raise RuntimeError('this model uses the dis flow backend: compute flow outside')


#: The stand-in's public name. The class keeps its own: an exported file records it as the
#: submodule's ``original_name``, which :mod:`xirvio_ros.modelfile.load` checks.
NoFlowBackend = _NoFlowBackend


class ExportedXirvio(nn.Module):
    """The network with the flow backend it needs, as one scriptable module."""

    def __init__(self, model: Xirvio, raft: RaftBackend | None) -> None:
        """Wrap ``model``; ``raft`` for ``raft_small`` models, None for ``dis``."""
        super().__init__()
        self.model = model
        self.raft = raft if raft is not None else _NoFlowBackend()

    @torch.jit.export
    def encode_flow(self, flow: Tensor) -> Tensor:
        """``[B, 2, H, W]`` -> ``[B, N_C]``."""
        return self.model.encode_flow(flow)

    @torch.jit.export
    def encode_pair(self, img0: Tensor, img1: Tensor) -> tuple[Tensor, Tensor]:
        """RAFT-S flow and its encoding of two uint8 RGB batches ``[B, 3, H, W]``."""
        flow = self.raft(img0, img1)
        return flow, self.model.encode_flow(flow)

    @torch.jit.export
    def infer(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Critic-selected pose, covariance, weights, scores and selected iteration."""
        return self.model.infer(visual, imu, iterations, samples)

    @torch.jit.export
    def infer_adaptive(
        self,
        visual: Tensor,
        imu: Tensor,
        iterations: int,
        samples: int,
        threshold: float,
        patience: int,
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """:meth:`infer` with at most ``iterations``, stopped once the critic has converged."""
        return self.model.infer_adaptive(visual, imu, iterations, samples, threshold, patience)

    # infer split in three for a runner of G_T's iterations outside the file (native/).
    @torch.jit.export
    def iteration_inputs(
        self, visual: Tensor, imu: Tensor, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor, list[Tensor]]:
        """:meth:`Xirvio.iteration_inputs <xirvio_ros.model.xirvio.Xirvio.iteration_inputs>`."""
        return self.model.iteration_inputs(visual, imu, samples)

    @torch.jit.export
    def iteration_gains(self, iterations: int, scale: Tensor) -> Tensor:
        """Each iteration's ``[I, 6]`` factors from G_T's head to the pose step."""
        return self.model.iteration_gains(iterations, scale)

    @torch.jit.export
    def critic_scores(self, poses: Tensor, encodings: Tensor, cond: Tensor) -> Tensor:
        """Critic scores ``[M B, I]`` of the draws' poses ``[M B, I, S, 6]``."""
        return self.model.critic_scores(poses, encodings, cond)

    @torch.jit.export
    def critic_context(self, encodings: Tensor, cond: Tensor) -> CriticContext:
        """Return the critic's per-call part (its projection of the encodings and its FiLM)."""
        return self.model.critic_context(encodings, cond)

    @torch.jit.export
    def critic_scores_in(self, poses: Tensor, ctx: CriticContext) -> Tensor:
        """Return the critic scores ``[M B, n]`` of a chunk of poses in the call's context."""
        return self.model.critic_scores_in(poses, ctx)

    @torch.jit.export
    def summarise(
        self, poses: Tensor, scores: Tensor, weights: Tensor, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """:meth:`infer`'s outputs from the draws' poses and their critic scores."""
        return self.model.summarise(poses, scores, weights, samples)

    def forward(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Return the same as :meth:`infer`."""
        return self.infer(visual, imu, iterations, samples)


def metadata(cfg: XirvioConfig, ckpt: dict[str, Any]) -> dict[str, Any]:
    """Return the ``xirvio.json`` contract of a model trained as ``ckpt`` describes."""
    train = ckpt.get('train', {})
    return {
        'format_version': FORMAT_VERSION,
        'variant': cfg.variant,
        'window_frames': cfg.window_frames,
        'imu_samples_per_step': cfg.imu_samples,
        'image_size': list(cfg.image_hw),
        'feature_width': cfg.feature_width,
        'modalities': list(cfg.modalities),
        'flow_backend': {
            'name': cfg.flow_backend,
            'preset': train.get('dis_preset', 'medium'),
            'flow_size': list(cfg.flow_input_hw),
            'raft_updates': cfg.raft_updates,
        },
        'iterations_trained': cfg.iterations,
        'frame_interval_s': float(ckpt.get('frame_interval_s') or DEFAULT_FRAME_INTERVAL_S),
        'imu_convention': IMU_CONVENTION,
        'imu_normalisation': {'mean': list(cfg.imu_mean), 'std': list(cfg.imu_std)},
        'training': {
            'data': ckpt.get('data', []),
            'steps': ckpt.get('state', {}).get('step', 0),
            'windows': ckpt.get('windows', 0),
        },
        'package_version': __version__,
        'config': cfg.to_dict(),
        **({'uncertainty': ckpt['calibration']} if ckpt.get('calibration') else {}),
        **_camera(cfg),
    }


def _camera(cfg: XirvioConfig) -> dict[str, Any]:
    """Metadata ``camera``: the canonical camera at the image size, and the flow's view size."""
    if tuple(cfg.view_hw) == (0, 0):
        return {}
    model = canonical_camera(cfg.image_hw)
    return {
        'camera': {
            'source': f'KITTI odometry {CANONICAL_SOURCE} left camera, resized per axis',
            'k': [model.fx, model.fy, model.cx, model.cy],
            'size': list(cfg.image_hw),
            'view_size': list(cfg.view_hw),
        }
    }


def earlier_model(path: Path) -> str | None:
    """
    Return why ``--overwrite`` may not replace ``path`` (None: an xirvio model file).

    The mark of a model is inside the file: a TorchScript archive whose ``xirvio.json`` is an
    object with ``package_version`` and ``format_version``, as export and calibrate write it
    (read from the zip directory, without loading the model). Any other TorchScript file,
    and any other file, is the user's.
    """
    import zipfile

    what = 'not an exported xirvio model'
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            meta_names = [n for n in names if n.split('/')[-2:] == ['extra', METADATA_NAME]]
            if not any(n.endswith('/constants.pkl') for n in names):
                return f'{what} (not a TorchScript archive)'
            if len(meta_names) != 1:
                return f'{what} (a TorchScript file without {METADATA_NAME})'
            meta = json.loads(archive.read(meta_names[0]).decode('utf-8'))
    except (zipfile.BadZipFile, OSError, ValueError, UnicodeDecodeError, RuntimeError):
        return f'{what} (not a TorchScript archive, or its {METADATA_NAME} is not JSON)'
    if not isinstance(meta, dict) or not {'package_version', 'format_version'} <= set(meta):
        return f'{what} (its {METADATA_NAME} has no package_version: not written by xirvio)'
    return None


def check_model_output(
    out: str | Path, overwrite: bool = False, inputs: tuple[str | Path, ...] = ()
) -> None:
    """
    Check the output of an export before any work (:func:`~xirvio_ros.files.checks.check_output`).

    Raises
    ------
    XirvioError
        Also when ``out`` does not end in ``.ts``: eval and the node tell models by it.

    """
    check_not_input(out, inputs)
    if Path(out).suffix != '.ts':
        raise XirvioError(f'{out}: name the exported model NAME.ts (eval and the node expect it)')
    check_output(out, overwrite, inputs, folder=False, replaceable=earlier_model)


def export_model(
    model: Xirvio,
    cfg: XirvioConfig,
    ckpt: dict[str, Any],
    out: str | Path,
    raft_weights: str | Path | None = 'default',
    overwrite: bool = False,
    inputs: tuple[str | Path, ...] = (),
) -> dict[str, Any]:
    """
    Script ``model`` and save it with its metadata to ``out`` (written atomically).

    ``out`` must not exist unless ``overwrite``, and may not be one of ``inputs``. The scripted
    model must give finite outputs on zeros (:func:`smoke_test`), or nothing is written.
    """
    path = Path(out)
    check_model_output(path, overwrite, inputs)
    began = path_identity(path)  # the only file the final rename may replace
    raft = RaftBackend(cfg, raft_weights) if cfg.flow_backend == 'raft_small' else None
    wrapper = ExportedXirvio(model.eval(), raft).eval()
    scripted = torch.jit.script(wrapper)
    meta = metadata(cfg, ckpt)
    smoke_test(scripted, meta, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()  # in memory: torch's file writer aborts the process on a full disk
    torch.jit.save(scripted, buffer, _extra_files={METADATA_NAME: json.dumps(meta, indent=1)})
    write_bytes_atomic(path, buffer.getbuffer(), began)  # no .NAME.tmp left on any failure
    return meta


def export_checkpoint(
    ckpt_path: str | Path,
    out: str | Path,
    raft_weights: str | Path | None = 'default',
    overwrite: bool = False,
) -> dict[str, Any]:
    """
    Export a training checkpoint to a TorchScript file (``xirvio export``; see export_model).

    An exported ``.ts`` file is exported again (:func:`export_model_file`).
    """
    from xirvio_ros.learning.checkpoint import checkpoint_config, model_from_checkpoint

    if Path(ckpt_path).suffix == '.ts':
        return export_model_file(ckpt_path, out, overwrite)
    check_model_output(out, overwrite, (ckpt_path,))  # before the checkpoint is read
    model, ckpt = model_from_checkpoint(ckpt_path)
    cfg = checkpoint_config(ckpt, ckpt_path)
    return export_model(model, cfg, ckpt, out, raft_weights, overwrite, (ckpt_path,))


def export_model_file(
    model_path: str | Path, out: str | Path, overwrite: bool = False
) -> dict[str, Any]:
    """
    Export the network of an exported ``model_path`` again, with this version's code.

    The weights (RAFT's too) and the metadata are the file's (``package_version`` becomes this
    one's), so a file written before a change of the exported code (``infer_adaptive``, the
    per-call work done once) gains it with nothing else changed. ``out`` is checked as an
    export's output and written atomically.
    """
    from xirvio_ros.modelfile.load import load_exported

    check_model_output(out, overwrite, (model_path,))
    began = path_identity(out)
    module, meta = load_exported(model_path)
    cfg = XirvioConfig.from_dict(meta['config'])
    model = Xirvio(cfg)
    model.load_state_dict(module.model.state_dict())
    raft = None
    if cfg.flow_backend == 'raft_small':
        raft = RaftBackend(cfg, None)
        raft.load_state_dict(module.raft.state_dict())
    scripted = torch.jit.script(ExportedXirvio(model.eval(), raft).eval())
    meta = {**meta, 'package_version': __version__}
    smoke_test(scripted, meta, out)
    buffer = io.BytesIO()
    torch.jit.save(scripted, buffer, _extra_files={METADATA_NAME: json.dumps(meta, indent=1)})
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(Path(out), buffer.getbuffer(), began)
    return meta


def calibrate_model_file(
    model_path: str | Path,
    calibration: dict[str, Any],
    out: str | Path,
    overwrite: bool = False,
) -> dict[str, Any]:
    """
    Write ``model_path`` again to ``out`` with ``calibration`` as its ``uncertainty`` metadata.

    The network is the file's own, unchanged (``xirvio calibrate``); ``out`` is checked as an
    export's output and written atomically.
    """
    from xirvio_ros.modelfile.load import check_metadata, load_exported

    check_model_output(out, overwrite, (model_path,))
    began = path_identity(out)
    module, meta = load_exported(model_path)
    meta = {**meta, 'uncertainty': calibration}
    check_metadata(meta, out)  # a bad calibration is refused before anything is written
    buffer = io.BytesIO()
    torch.jit.save(module, buffer, _extra_files={METADATA_NAME: json.dumps(meta, indent=1)})
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(Path(out), buffer.getbuffer(), began)
    return meta
