import numpy as np
import pytest
from wingman.validation.loop.simulate import Run


@pytest.fixture
def make_run():
    """Build a synthetic Run from a sigma array (leader at rest at the origin, zero offsets)."""

    def _make(t_s: np.ndarray, sigma: np.ndarray, xhat_error: np.ndarray | None = None) -> Run:
        k, n, _ = sigma.shape
        x0 = np.zeros((k, 6))
        err = np.zeros((k, n, 6)) if xhat_error is None else xhat_error
        return Run(
            scenario="synthetic",
            plant="none",
            t_s=t_s,
            x=sigma.copy(),
            x0=x0,
            xhat=err,
            u_mps2=np.zeros((k, n, 3)),
            tau_s=np.zeros(k),
            offsets=np.zeros((n, 6)),
        )

    return _make
