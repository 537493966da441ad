"""Helpers shared by the test modules (imported as ``_helpers``; pytest puts tests/ on the path)."""


def feedthrough(system):
    """``{(input name, output name): HasDirectFeedthrough}`` for every port pair."""
    return {(system.get_input_port(i).get_name(), system.get_output_port(j).get_name()):
            system.HasDirectFeedthrough(i, j)
            for i in range(system.num_input_ports())
            for j in range(system.num_output_ports())}
