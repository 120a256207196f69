# Copyright 2026 xirvio_ros maintainers
# Licensed under the Apache License, Version 2.0
"""ament_pep257 over the package; skipped where ament is absent."""

import pytest

main = pytest.importorskip("ament_pep257.main", reason="ament_pep257 not available (no ROS 2)")


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257() -> None:
    rc = main.main(argv=[".", "test"])
    assert rc == 0, "Found code style errors / warnings"
