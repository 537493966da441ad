"""Helpers shared by the test modules (imported as ``_helpers``; pytest puts tests/ on the path)."""

import pytest


def feedthrough(system):
    """``{(input name, output name): HasDirectFeedthrough}`` for every port pair."""
    return {(system.get_input_port(i).get_name(), system.get_output_port(j).get_name()):
            system.HasDirectFeedthrough(i, j)
            for i in range(system.num_input_ports())
            for j in range(system.num_output_ports())}


def installed(name: str) -> bool:
    """Whether the Python distribution ``name`` is installed."""
    from importlib import metadata

    try:
        metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return False
    return True


#: Skip a test that needs a robot model of the optional ``models`` extra.
needs_models = pytest.mark.skipif(not installed("example-robot-data"),
                                  reason="needs the models extra: pip install -e '.[models]'")
