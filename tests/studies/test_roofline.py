"""The kernel's roofline (issue #27): the ceiling's loop against its NumPy twin, the vector width read from compiled
code, and the route kernel's SoC loop vectorised (a regression guard: a signed shifted index or the builtin min
makes it scalar again)."""

import numpy as np
import pytest

from dp_hev.studies.bench import _ceiling_lines
from dp_hev.studies.roofline import (BYTES_PER_EVALUATION, blend_min_rows, blend_min_rows_reference, measure_ceiling,
                                     packed_width_bits)


def test_the_ceiling_loop_is_its_numpy_twin():
    rng = np.random.default_rng(3)
    vn = np.cumsum(rng.random((3, 24)), axis=1)
    vn[1, 5] = np.inf                                    # infeasible successors stay infeasible
    out = np.full((3, 24), np.inf)
    out[2, :4] = 0.5
    costs = rng.random(7)
    exp = blend_min_rows_reference(out, vn, 17, costs, 0.375)
    blend_min_rows(out, vn, 17, costs, 0.375)
    np.testing.assert_allclose(out[:, :17], exp, rtol=1e-14)
    assert np.isinf(out[1, 4]) and np.isinf(out[1, 5]) and np.isfinite(out[1, 6])
    assert np.all(np.isinf(out[:2, 17:])) and np.all(out[2, :4] <= 0.5)   # columns past n_nodes untouched


@pytest.mark.parametrize("asm, bits", [("vfmadd231pd %ymm1, %ymm2, %ymm3\nvmovsd %xmm0", 256),
                                       ("vmulpd %zmm1, %zmm2, %zmm3", 512), ("mulpd %xmm1, %xmm2", 128),
                                       ("vfmadd231sd %xmm1, %xmm2, %xmm3\nvminsd %xmm1, %xmm2, %xmm3", 64)])
def test_the_vector_width_is_read_from_packed_arithmetic(asm, bits):
    assert packed_width_bits(asm) == bits


@pytest.mark.slow
def test_the_route_kernels_soc_loop_is_vectorised_and_the_ceiling_measured():
    ce = measure_ceiling(n_soc=64, n_threads=1)
    assert ce["kernel_vector_width_bits"] >= 128 and ce["vector_width_bits"] >= 128
    assert ce["ceiling_evaluations_per_second"] > 1e8 and ce["memory_bandwidth_bytes_per_second"] > 1e9
    assert ce["bandwidth_bound_evaluations_per_second"] == pytest.approx(
        ce["memory_bandwidth_bytes_per_second"] / BYTES_PER_EVALUATION)
    res = {"ceiling": ce,
           "kernel_fixed": {"fraction_of_ceiling": 0.5, "stage_shape": [43, 301]},
           "kernel_state": {"fraction_of_ceiling": 0.25, "stage_shape": [23, 43, 301]}}
    text = "\n".join(_ceiling_lines(res))
    assert "fixed 50%, state 25%" in text and f"{ce['kernel_vector_width_bits']}-bit" in text
