import numpy as np
import pytest

import duffing_lattice as dl


@pytest.fixture(scope="session")
def hardening():
    return dl.preset("paper-hardening")


@pytest.fixture(scope="session")
def softening():
    return dl.preset("paper-softening")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_chain(rng, N=9, alpha=2, boundary="fixed", sign=1, chi_nl=True, Theta=0.34):
    return dl.Chain(
        zeta_eps=rng.uniform(0.1, 0.5, N), mu=rng.uniform(-6, 1, N), K=rng.uniform(0.5, 1.5, N),
        chi_l=tuple(rng.uniform(0.2, 2.0, alpha)),
        chi_nl=tuple(rng.uniform(0.1, 1.0, alpha)) if chi_nl else (),
        sign=sign, eps=0.01, Theta=Theta, boundary=boundary)
