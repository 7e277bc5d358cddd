"""modular_pkm.support.blas: BLAS single-threaded inside the hot paths, restored outside them."""
import numpy as np
import pytest
from threadpoolctl import threadpool_info

from modular_pkm.support.blas import single_threaded_blas


def blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def two_threads():
    """BLAS at 2 threads for the test (so that '1 inside' means something on any machine)."""
    from threadpoolctl import threadpool_limits

    np.linalg.svd(np.eye(3))                    # numpy's OpenBLAS is loaded
    with threadpool_limits(limits=2, user_api="blas"):
        if not blas_threads() or min(blas_threads()) < 2:
            pytest.skip("BLAS cannot run two threads here")
        yield


def test_single_threaded_inside_restored_after_nested(two_threads):
    before = blas_threads()
    with single_threaded_blas():
        assert set(blas_threads()) == {1}
        with single_threaded_blas():
            assert set(blas_threads()) == {1}
        assert set(blas_threads()) == {1}         # the inner exit did not restore early
    assert blas_threads() == before


def test_decorator_restores_after_an_exception(two_threads):
    seen = []

    @single_threaded_blas()
    def work():
        seen.append(blas_threads())
        raise RuntimeError("boom")

    before = blas_threads()
    with pytest.raises(RuntimeError):
        work()
    assert set(seen[0]) == {1} and blas_threads() == before


def test_a_blas_loaded_later_is_limited_too(two_threads):
    """scipy brings its own OpenBLAS; a scan made before it was imported must not miss it."""
    with single_threaded_blas():
        pass                                      # scan with whatever is loaded now
    import importlib

    from threadpoolctl import threadpool_limits

    importlib.import_module("scipy.linalg")

    with threadpool_limits(limits=2, user_api="blas"):
        with single_threaded_blas():
            assert set(blas_threads()) == {1}
