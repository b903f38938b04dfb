"""The fast path's one-thread scope pins torch's intra-op pool and gives it back."""

import torch

from twin.estimation.blas import single_blas_thread


def test_torch_runs_on_one_thread_inside_and_is_restored():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with single_blas_thread():
            assert torch.get_num_threads() == 1
            with single_blas_thread():  # nested use keeps it pinned
                assert torch.get_num_threads() == 1
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
