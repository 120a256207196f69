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

"""The options the perf scripts that score a model on the learning benchmark's sequences share."""

import argparse
from pathlib import Path


def add_eval_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--model``, ``--data``, ``--seqs``, ``--cache`` (the shipped model on 05, 07, 10)."""
    parser.add_argument('--model', type=Path, default=Path('models/xirvio_synth.ts'))
    parser.add_argument('--data', type=Path, nargs='+', required=True)
    parser.add_argument('--seqs', nargs='+', default=['05', '07', '10'])
    parser.add_argument('--cache', type=Path)
