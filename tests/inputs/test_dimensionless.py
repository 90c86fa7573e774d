"""Derived groups (SPEC §2), including the corrected Stokes number."""
import math

import pytest

from segdrop.inputs.dimensionless import derive


def test_thesis_case_values():
    p = derive(N0=300, eps=0.04, chi=1 / 3, Re_d=10)
    assert p.Re_p == pytest.approx(5 * 10 / (6 * 300))
    assert p.nu == pytest.approx(0.04 / p.Re_p)
    assert p.phi == pytest.approx(300 * 0.04**3)
    assert p.screening_length == pytest.approx(0.04 / (2 * p.Re_p))
    assert p.U_d_HR == pytest.approx(1.2 * 300 * 0.04)


def test_stokes_number_matches_its_dimensional_definition():
    """St = rho_p d^2 U / (18 mu L) with U = d^2 g_R / (18 nu chi): built from dimensional numbers.

    The thesis's eq. 4.3 prints (d/L)^2; the definition gives (d/L)^1 (see segdrop.inputs.dimensionless)."""
    rho_f, chi, nu, d, L, g = 1000.0, 1 / 3, 1e-6, 1e-4, 2.5e-3, 9.81
    rho_p = rho_f / chi
    g_r = (1 - chi) * g
    U = d**2 * g_r / (18 * nu * chi)
    mu = rho_f * nu
    st_definition = rho_p * d**2 * U / (18 * mu * L)
    froude2 = U**2 / (g_r * L)
    re_p = d * U / nu
    N0 = 300
    Re_d = 1.2 * N0 * re_p  # so that derive() reproduces this Re_p
    p = derive(N0=N0, eps=d / L, chi=chi, Re_d=Re_d)
    assert p.Re_p == pytest.approx(re_p, rel=1e-12)
    assert p.St == pytest.approx(st_definition, rel=1e-12)
    assert p.Fr2 == pytest.approx(froude2, rel=1e-12)
    assert not math.isclose(p.St, re_p * (d / L) ** 2 / (18 * chi), rel_tol=0.5)
