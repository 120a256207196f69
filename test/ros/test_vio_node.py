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

"""vio_node's stop signals during a start-up held in one long C++ call (a model's load)."""

import signal
import subprocess
import sys
import time

import pytest


#: A start-up that spends 30 s in one TorchScript call, where Python runs no signal handler.
HELD_START = '''
import sys
import torch
from xirvio_ros.ros.vio_node import StopRequest

unit = torch.jit.CompilationUnit("""
def spin(n: int) -> int:
    total = 0
    for i in range(n):
        total = (total + i) % 7
    return total
""")

stop = StopRequest()
stop.install()
print('starting', flush=True)
try:
    unit.spin(3_000_000_000)
except KeyboardInterrupt:
    sys.exit(0)
sys.exit(3)
'''


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_a_stop_during_a_long_model_load_ends_the_node_within_two_seconds(signum):
    proc = subprocess.Popen(
        [sys.executable, '-c', HELD_START], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        assert proc.stdout.readline().strip() == b'starting'
        time.sleep(0.5)  # inside the call
        sent = time.monotonic()
        proc.send_signal(signum)
        status = proc.wait(timeout=10)
        took = time.monotonic() - sent
    finally:
        proc.kill()
        proc.wait()
    assert status == 0 and took < 2.0, (status, took, proc.stderr.read())
