# Copyright 2026 xirvio_ros maintainers
# Licensed under the Apache License, Version 2.0
"""ament_flake8 over the package, as `colcon test` runs it; skipped where ament is absent."""

import pytest

main = pytest.importorskip("ament_flake8.main", reason="ament_flake8 not available (no ROS 2)")


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8() -> None:
    rc, errors = main.main_with_errors(argv=[])
    assert rc == 0, f"Found {len(errors)} code style errors / warnings:\n" + "\n".join(errors)
