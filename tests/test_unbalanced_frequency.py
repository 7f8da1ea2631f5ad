"""The phase network's admittance at another frequency (an island's frequency is an unknown):
at the network's own frequency it is the network's Y to the bit, and its d/dnu, assembled from
each model's written d Yprim / d f, is the central difference of Y(nu), on feeders holding
lines by matrices and by geometry, transformers and regulators, capacitors and sources."""

from __future__ import annotations

import numpy as np
import pytest
from feeders import CASES, FEEDERS

from mgflow.unbalanced.build import FrequencyNetwork, build_network
from mgflow.unbalanced.feeder import read_circuit


def _difference(frequency: FrequencyNetwork, nu: float) -> np.ndarray:
    """The five-point central difference of Y at nu: a switch's Y (a resistance of 1e-4 ohm
    whose earth-return reactance grows off the base frequency) is a resonance of width ~1e-2
    in nu, whose curvature defeats the three-point difference at any step."""
    h = 1e-5
    y = [frequency.admittance(nu + k * h).toarray() for k in (-2, -1, 1, 2)]
    result: np.ndarray = (8.0 * (y[2] - y[1]) - (y[3] - y[0])) / (12.0 * h)
    return result


@pytest.mark.parametrize("feeder", [f for f in FEEDERS if f.startswith(("13Bus", "34Bus", "37Bus", "4Bus-YD"))])
def test_the_admittance_slope_is_the_central_difference(feeder: str) -> None:
    circuit, _ = read_circuit(CASES / feeder)
    network = build_network(circuit)
    frequency = FrequencyNetwork(network)
    # away and back: Y refilled at the base frequency is the network's, its duplicates summed in
    # another order (a few ulps apart)
    frequency.admittance(1.01)
    y1 = frequency.admittance(1.0)
    own = network.equations.y
    assert np.array_equal(y1.indptr, own.indptr) and np.array_equal(y1.indices, own.indices)
    np.testing.assert_allclose(y1.data, own.data, rtol=4 * np.finfo(float).eps, atol=0)
    for nu in (1.0, 0.98):  # off the base frequency too
        slope = frequency.slope(nu).toarray()
        np.testing.assert_allclose(slope, _difference(frequency, nu), rtol=0, atol=1e-8 * np.abs(slope).max())
