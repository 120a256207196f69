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

"""Reading bags: a missing topic is one error that names the topics the bag has; counts."""

from dataclasses import replace

import pytest
from xirvio_ros.bag.reader import BAG_READS, bag_topics, iter_messages, require_topics
from xirvio_ros.core.errors import XirvioError


def test_require_topics_names_what_is_missing_and_what_is_there():
    require_topics('b', ['/a'], {'/a', '/b'})
    require_topics('b', [], set())
    with pytest.raises(XirvioError, match=r'^b: no topic /c, /d \(topics: /a, /b\)$'):
        require_topics('b', ['/c', '/a', '/d'], ['/b', '/a'])


def test_the_counts_say_how_often_bags_are_opened_and_read(synth_bag):
    before = replace(BAG_READS)
    bag_topics(synth_bag)  # opened, its topics read from the index: no pass
    assert (BAG_READS.opened - before.opened, BAG_READS.passes - before.passes) == (1, 0)
    for _ in iter_messages(synth_bag, ['/kitti/oxts/imu']):
        pass
    assert (BAG_READS.opened - before.opened, BAG_READS.passes - before.passes) == (2, 1)
