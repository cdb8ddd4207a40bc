"""Fixtures shared by the initialisation tests."""
import pytest
import torch

from avatarpose_core.body import load_body_model


@pytest.fixture(scope="module")
def model():
    """The bundled body model, on one torch thread (tiny batches: threading only costs on a shared 2-core
    machine); the thread count is restored afterwards."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield load_body_model()
    torch.set_num_threads(threads)
