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

"""Benchmarks that print measured rates: convert, runtime, synth, learn."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'convert': (
        'bench_convert',
        'bench_convert_synthetic',
        'ConvertBench',
    ),
    'learn': (
        'cut_sequence',
        'OTHER_CAMERAS',
        'piece_camera',
        'plan_learning_data',
        'RECIPE',
        'render_learning_data',
        'run_learning_benchmark',
        'training_degradations',
    ),
    'runtime': (
        'BackendBench',
        'bench_backend',
        'bench_warp',
        'Bound',
        'critic_weight_bytes',
        'iteration_bound',
        'iteration_weight_bytes',
        'lines',
        'WARP_CAMERAS',
        'warp_lines',
    ),
    'synth': (
        'bench_synth',
        'SynthBench',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
