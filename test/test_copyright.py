# Copyright 2026 xirvio_ros maintainers
# Licensed under the Apache License, Version 2.0
"""ament_copyright over the package; skipped where ament is absent."""

import pytest

main = pytest.importorskip(
    "ament_copyright.main", reason="ament_copyright not available (no ROS 2)"
)


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright() -> None:
    rc = main.main(argv=[".", "test"])
    assert rc == 0, "Found errors"
