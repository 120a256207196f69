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
An ``xirvio train --init`` checkpoint made of an exported model file's networks.

For a fine-tune of a model whose training run is gone (``runs/`` is not kept): the exported
file holds the whole state dict (the networks under ``model.``) and, in its metadata, the model
configuration, which is all ``--init`` reads. Optimiser state, the training options and the
uncertainty calibration are not carried (``--init`` starts a new run; training calibrates at
its end). The checkpoint is read back and loaded into a fresh model before this exits.

    python experiments/init_from_model.py models/xirvio_synth.ts runs/shipped_ckpt.pt
"""

import argparse
import json
from pathlib import Path

import torch
from xirvio_ros.learning.checkpoint import (
    CKPT_FORMAT,
    load_weights,
    read_checkpoint,
    write_checkpoint,
)
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.load import METADATA_NAME


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('model', type=Path, help='an exported .ts model')
    parser.add_argument('out', type=Path, help='the checkpoint to write (ckpt.pt)')
    args = parser.parse_args()
    extra = {METADATA_NAME: ''}
    scripted = torch.jit.load(str(args.model), map_location='cpu', _extra_files=extra)
    meta = json.loads(extra[METADATA_NAME])
    cfg = XirvioConfig.from_dict(meta['config'])
    own = Xirvio(cfg).state_dict()
    state = {k.removeprefix('model.'): v.clone() for k, v in scripted.state_dict().items()}
    missing = sorted(set(own) - set(state))
    if missing:
        raise SystemExit(f'{args.model}: {len(missing)} weights missing (e.g. {missing[0]})')
    ckpt = {
        'format': CKPT_FORMAT,
        'config': cfg.to_dict(),
        'train': {'dis_preset': meta['flow_backend']['preset']},
        'model': {k: state[k] for k in own},
        'state': {'step': int(meta['training']['steps'])},
        'data': meta['training']['data'],
        'windows': meta['training']['windows'],
        'frame_interval_s': meta['frame_interval_s'],
        'package_version': meta['package_version'],
    }
    write_checkpoint(ckpt, args.out)
    back = read_checkpoint(args.out)
    load_weights(Xirvio(XirvioConfig.from_dict(back['config'])), back, args.out)
    print(f'wrote {args.out}: {cfg.variant}, {len(own)} tensors, {ckpt["state"]["step"]} steps')


if __name__ == '__main__':
    main()
