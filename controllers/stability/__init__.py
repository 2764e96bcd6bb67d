r"""Stability of the delayed loop of Eq. 13: LMIs (Eq. 25), norm bound (Eq. 26-27), exact margins.

Closed loop
-----------
With an exact observer (``e = 0``, Sec. 4.1) Eq. 11 gives Eq. 13,
``rho' = M rho - N rho(t - tau)`` with ``M = I_N kron A`` and ``N = Pi kron B F``.
``A``, ``B`` and ``F = [f_p I3, f_v I3]`` act on each axis alike, so the loop is three copies of
the per-axis system with ``M = I_N kron A2`` and ``N = Pi kron (b2 f)``, ``f = [f_p, f_v]``:
everything here works on that ``2N``-dimensional system.

With a first-order inner-loop lag ``T`` (``lag_s``, the fidelity ladder's third rung) each
follower's acceleration follows the command through ``a' = (u - a) / T``. Per axis the state is
``[p, v, a]``, ``A3 = [[0, 1, 0], [0, 0, 1], [0, 0, -1/T]]``, ``b3 = [0, 0, 1/T]^T``,
``f3 = [f_p, f_v, 0]``, and ``M = I_N kron A3``, ``N = Pi kron (b3 f3)`` (``3N``-dimensional).
Every routine below takes the lag from :class:`ClosedLoop`.

One public face over one file per method: :mod:`.loop` (the closed loop, the LMI outcome),
:mod:`.exact` (the exact margin per mode), :mod:`.roots` (rightmost roots), :mod:`.lmi` (the
Jensen LMI of Eq. 25 and the norm bound of Eq. 26-27), :mod:`.modal` (the real modal form of
Pi), :mod:`.blocks` (LMIs block by block), :mod:`.legendre` (Wirtinger and Bessel-Legendre),
:mod:`.interval` (interval time-varying delay), :mod:`.sampled` (the loop as simulated) and
:mod:`.network` (observer and network spectral radii). String stability and the Eq. 26-27
range are :mod:`wingman.controllers.string_stability` and :mod:`wingman.controllers.norm_bound`.
"""

from wingman.controllers.stability.blocks import (
    Builder,
    largest_certified,
)
from wingman.controllers.stability.exact import (
    ModeMargin,
    exact_delay_margin,
    mode_margin,
)
from wingman.controllers.stability.interval import (
    IntervalDelayLmi,
    lmi_interval_max_tau,
)
from wingman.controllers.stability.legendre import (
    LegendreDelayLmi,
    legendre_derivative_coefficients,
    lmi_bessel_max_tau,
    lmi_legendre_max_tau,
    lmi_wirtinger_max_tau,
)
from wingman.controllers.stability.lmi import (
    DelayLmi,
    lmi_max_tau,
    norm_bound_max_tau,
)
from wingman.controllers.stability.loop import (
    MAX_WHOLE_LMI_STATES,
    MODAL_COND_MAX,
    PROBE_FRACTIONS,
    SETTLED,
    SOLVERS,
    STRICTNESS,
    ClosedLoop,
    LmiResult,
)
from wingman.controllers.stability.modal import (
    DelaySystem,
    real_modal_form,
    real_schur_blocks,
)
from wingman.controllers.stability.network import (
    network_spectral_radius,
    observer_spectral_radius,
)
from wingman.controllers.stability.roots import (
    chebyshev_differentiation,
    delay_system_roots,
    spectral_abscissa,
)
from wingman.controllers.stability.sampled import (
    DiscreteMargin,
    companion_matrix,
    delayed_recursion_spectral_radius,
    discrete_axis_model,
    discrete_delay_margin,
    discrete_spectral_radius,
    distinct_eigenvalues,
    zoh_discretise,
)

__all__ = [
    "MAX_WHOLE_LMI_STATES",
    "MODAL_COND_MAX",
    "PROBE_FRACTIONS",
    "SETTLED",
    "SOLVERS",
    "STRICTNESS",
    "Builder",
    "ClosedLoop",
    "DelayLmi",
    "DelaySystem",
    "DiscreteMargin",
    "IntervalDelayLmi",
    "LegendreDelayLmi",
    "LmiResult",
    "ModeMargin",
    "chebyshev_differentiation",
    "companion_matrix",
    "delay_system_roots",
    "delayed_recursion_spectral_radius",
    "discrete_axis_model",
    "discrete_delay_margin",
    "discrete_spectral_radius",
    "distinct_eigenvalues",
    "exact_delay_margin",
    "largest_certified",
    "legendre_derivative_coefficients",
    "lmi_bessel_max_tau",
    "lmi_interval_max_tau",
    "lmi_legendre_max_tau",
    "lmi_max_tau",
    "lmi_wirtinger_max_tau",
    "mode_margin",
    "network_spectral_radius",
    "norm_bound_max_tau",
    "observer_spectral_radius",
    "real_modal_form",
    "real_schur_blocks",
    "spectral_abscissa",
    "zoh_discretise",
]
