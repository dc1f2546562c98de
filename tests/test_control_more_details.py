"""Details of the control layer that no other fast test pins down, each against an independent reference
(a closed form, a brute-force search or the documented rule):

- the gains of a controller without a schedule: its fixed ``K`` repeated over the speeds asked for;
- the determinant rule of the KNV column update (KNV method 0): the unit coordinates that maximise
  ``|det X|`` with the other columns fixed, ``c ~ S^T w`` by the determinant lemma, checked against a
  search over the unit circle;
- the stability radius ``min_w sigma_min(i w I - A)`` of a strongly non-normal matrix, against its
  closed form at ``w = 0``, and the level-set iteration stopping once an iterate no longer improves
  (one Hamiltonian eigenproblem here, not the ``maxiter`` of them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supercav.control.design import Controller
from supercav.control.placement._kernel import _column_update
from supercav.control.placement._special import stability_radius


def test_gains_without_a_schedule_repeat_the_fixed_gain():
    K = np.array([[1.0, -2.0, 3.0], [0.5, 0.25, -4.0]])
    c = Controller(name="gain", K=K, state_names=("w", "q", "theta"), input_names=("d_f", "d_c"),
                   feedback_states=("w", "q", "theta"))
    # one (m, n) gain per speed, whatever the speed and sigma (there is nothing to interpolate)
    g = c.gains([70.0, 75.0, 80.0], [0.02, 0.03, 0.04])
    assert g.shape == (3, 2, 3) and all(np.array_equal(gi, K) for gi in g)
    assert np.array_equal(c.gains(75.0, 0.03), K[None])   # a scalar speed: one row


def test_knv_determinant_rule_maximises_the_determinant():
    rng = np.random.default_rng(3)
    n, j = 3, 1
    X = rng.normal(size=(n, n))
    W = np.linalg.inv(X)
    S = np.linalg.qr(rng.normal(size=(n, 2)))[0]     # an orthonormal basis of a 2-D admissible subspace
    c, v = _column_update(W[None], S[None], j, real=True, rule="det")
    # determinant lemma: det(X with column j = S c) = det(X) * (W[j] S c); over unit c its modulus is largest
    # at c = S^T W[j] / |S^T W[j]| (the sign making W[j] v > 0)
    ref = S.T @ W[j] / np.linalg.norm(S.T @ W[j])
    assert np.allclose(c[0], ref, rtol=0.0, atol=1e-14) and np.allclose(v[0], S @ ref, rtol=0.0, atol=1e-14)

    def dets(cs):   # |det X| with column j replaced by S c, for the rows c of cs
        Y = np.broadcast_to(X, (cs.shape[0], n, n)).copy()
        Y[:, :, j] = cs @ S.T
        return np.abs(np.linalg.det(Y))

    # brute force over the unit circle of coordinates: none beats it (the search is 1e-3 rad fine)
    phi = np.linspace(0.0, 2.0 * np.pi, 6284)
    best = dets(np.column_stack([np.cos(phi), np.sin(phi)])).max()
    assert dets(c)[0] >= best * (1.0 - 1e-12)


def test_stability_radius_of_a_non_normal_matrix_and_its_stopping_rule(monkeypatch):
    A = np.array([[-1.0, 1000.0], [0.0, -2.0]])
    # sigma_min(i w I - A) is smallest at w = 0 here (even in w; the level set of the first iterate finds no
    # lower value): sigma_min(A)^2 = 2 det^2 / (S + sqrt(S^2 - 4 det^2)), S = ||A||_F^2 = 1000005, det = 2
    S = 1000005.0
    exact = math.sqrt(8.0 / (S + math.sqrt(S * S - 16.0)))
    solves = []
    eigvals = np.linalg.eigvals

    def counting(M):
        solves.append(M.shape[0])
        return eigvals(M)

    monkeypatch.setattr(np.linalg, "eigvals", counting)
    r = stability_radius(A)
    assert r == pytest.approx(exact, rel=1e-12, abs=0.0)   # 0.002: the SVD at w = 0, rounding only
    # one eigenproblem of A, then the 4 x 4 Hamiltonian of the level g: its midpoints do not improve on g by
    # tol (1e-10 relative), so the iteration stops there (an iteration that only stopped on a worse iterate
    # would solve maxiter = 60 Hamiltonians for nothing)
    assert solves == [2, 4]
