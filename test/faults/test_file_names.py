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
Fault class: file names. A name that is not UTF-8 is written and read like any other.

A comment names the case of issue 20's table a test comes from (A17, A18). The tools run in a
child process: a crash there (cv2 crashed with SIGSEGV on such a name) cannot take the tests
down.
"""

import os

from faultkit import run_xirvio


#: Bytes 0xff 0xfe in a Linux file name, as Python spells them (os.fsdecode).
NOT_UTF8 = os.fsdecode(b'\xff\xfe')


def test_names_that_are_not_utf8_are_written_and_read(tmp_path):
    # A17, A18: cv2.imwrite and cv2.imread crashed (SIGSEGV) on such a name.
    data = tmp_path / f'odo{NOT_UTF8}'
    made = run_xirvio('synth', '--out', data, '--frames', 4, '--size', '32x64', '--quiet')
    assert made.returncode == 0, made.stderr
    assert len(list((data / 'sequences' / '00' / 'image_2').glob('*.png'))) == 4
    bag = run_xirvio('kitti2bag', data, '-o', tmp_path / 'bag', '--quiet')
    assert bag.returncode == 0, bag.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag', data.name]  # no partial left
