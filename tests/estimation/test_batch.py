"""The excitation's normal matrix, summed sample by sample (compiled when numba imports)."""

import numpy as np

from hydrolog.estimation.batch import normal_matrix


def test_normal_matrix_is_the_weighted_gram_matrix_of_the_used_rows_in_any_pieces():
    rng = np.random.default_rng(2)
    Phi = rng.normal(size=(300, 4, 17))
    Phi[:, :, 5:] *= rng.random((300, 4, 12)) < 0.3  # the regressor's zeros are skipped
    use = rng.random(300) < 0.8
    w = np.array([0.5, 1.0, 2.0, 0.25])
    A = Phi[use] * w[None, :, None]
    H = np.zeros((17, 17))
    normal_matrix(Phi, use, w, H)
    np.testing.assert_allclose(H, np.einsum("kin,kim->nm", A, A), rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(H, H.T)
    Hp = np.zeros((17, 17))
    for a, b in ((0, 7), (7, 150), (150, 300)):
        normal_matrix(Phi[a:b], use[a:b], w, Hp)
    np.testing.assert_array_equal(Hp, H)  # the same additions in the same order
