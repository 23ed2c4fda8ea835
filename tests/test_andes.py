"""Our linearization against ANDES on the chapter-4 PSS-only SMIB, and against the print.

The ANDES half is skipped when ANDES is not installed (the ``peers`` extra, which
``make test`` installs). The first ANDES run of a machine also generates ANDES's code into
the temp dir (~5 s).
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from pipeline.physics import plant as physics
from pipeline.physics.andes_smib import andes_smib_modes, sort_eigenvalues
from pipeline.replication.chapter import ROOT
from pipeline.io.model_file import load_models

# Decimals printed for each entry of A (Ch. 4 §4.2): '377', '-.1317', '-.1104', '-.2356',
# '-.463', '.1667', '15.47', '-194.81', '-16.667'; zeros are structural.
PRINTED_DECIMALS = np.array([[0, 0, 0, 0], [4, 0, 4, 0], [4, 0, 3, 4], [2, 0, 2, 3]])


@pytest.fixture(scope="module")
def smib():
    plant = physics.load_plant(ROOT / "data/physics/plants.toml", "textbook_smib")
    return plant, physics.operating_point(plant)


@pytest.fixture(scope="module")
def printed():
    return load_models(ROOT / "data/models/chapter4.toml")["smib_pss"]


def test_textbook_data_gives_the_printed_A(smib, printed):
    lin = physics.linearize(*smib)
    np.testing.assert_allclose(lin.A, printed.A, rtol=2e-4, atol=1e-4)
    np.testing.assert_allclose(lin.B[:, [4]], printed.B, rtol=1e-12)
    # Every entry but one rounds to the printed digits; A[4][3] = −KA·K6/TA comes out
    # −194.838 against the printed −194.81 (see reports/physics).
    within = np.abs(lin.A - printed.A) <= 0.5 * 10.0 ** -PRINTED_DECIMALS.astype(float) + 1e-12
    assert not within[3, 2]
    within[3, 2] = True
    assert within.all(), np.argwhere(~within)


@pytest.fixture(scope="module")
def andes_modes(smib):
    pytest.importorskip("andes")
    plant, op = smib
    return andes_smib_modes(plant, op)


def test_andes_identifies_the_four_modes(andes_modes):
    # Dropped: SEXS's cancelled lead-lag at exactly -1/TB = -1, and GENROU's e'd, e''d, e''q
    # at about -1/1e-6 s.
    dropped = np.sort(andes_modes.dropped.real)
    assert np.allclose(andes_modes.dropped.imag, 0.0)
    assert dropped[-1] == pytest.approx(-1.0, abs=1e-9)
    assert np.all(dropped[:-1] < -1e5)
    assert np.all(andes_modes.share > 0.99)


def test_andes_and_our_linearization_agree(smib, andes_modes):
    plant, _ = smib
    # Same data, same base speed (ANDES uses 2 pi f, not the printed 377).
    like = replace(plant, machine=replace(plant.machine, omega0=2 * math.pi * 60.0))
    ours = sort_eigenvalues(np.linalg.eigvals(
        physics.linearize(like, physics.operating_point(like)).A))
    got = andes_modes.kept
    # GENROU equals the flux-decay machine only as its fast time constants (1e-6 s here)
    # go to 0; the gap shrinks in proportion to them (5e-5 at 1e-5 s, 5e-6 at 1e-6 s on the
    # swing mode). 1e-5 relative leaves a margin of about 10 over what is seen.
    assert np.all(np.abs(got - ours) <= 1e-5 * np.abs(ours)), (got, ours)
    assert got[0].real == pytest.approx(ours[0].real, abs=2e-5)
    assert got[0].imag == pytest.approx(-7.0073, abs=1e-4)


def test_andes_given_p_and_q_finds_our_operating_point(smib, andes_modes):
    """ANDES gets P and Q only (not our Vt): its power flow and machine initialization must
    land on the terminal voltage and rotor angle our operating-point solver found."""
    _, op = smib
    # ANDES's line keeps a resistance of about 1e-8 pu although r = 0 is asked (its slack
    # takes 0.99999999 of the 1.0 injected): that moves V by about 1.2e-8.
    assert andes_modes.Vt == pytest.approx(op.Vt, abs=5e-8)
    assert andes_modes.delta == pytest.approx(op.x[0], abs=1e-6)
