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

"""Files: outputs whole or not at all, ownership marks, run locks, text, images and plots."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'atomic': (
        'changed_error',
        'CLEANUP_SIGNALS',
        'not_written',
        'path_identity',
        'signals_held',
        'write_bytes_atomic',
    ),
    'checks': (
        'check_apart',
        'check_folder',
        'check_not_input',
        'check_output',
        'resolved_path',
    ),
    'folders': (
        'atomic_dir',
        'PARTIAL_MARK',
        'remove_stale_partials',
    ),
    'images': (
        'read_image_file',
        'write_image_file',
    ),
    'lock': ('run_lock',),
    'ownership': (
        'MANIFEST',
        'not_owned',
        'owned_by',
        'read_manifest',
        'Replaceable',
        'write_manifest',
    ),
    'plots': (
        'plot_iterations',
        'plot_per_iteration',
        'plot_policy',
        'plot_replay',
        'plot_trajectories',
    ),
    'text': (
        'describe_os_error',
        'not_writable',
        'read_text',
        'write_failure',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
