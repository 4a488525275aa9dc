import os

os.environ.setdefault("WARP_CACHE_PATH", os.path.join(os.path.expanduser("~"), ".cache", "warp"))

import pytest  # noqa: E402
import torch  # noqa: E402

from assembly_common.warp_runtime import init_warp  # noqa: E402

init_warp()


@pytest.fixture(scope="session")
def device() -> str:
    """Tests run on CPU here; set ASSEMBLY_TEST_DEVICE=cuda:0 to run the same suite on a GPU."""
    return os.environ.get("ASSEMBLY_TEST_DEVICE", "cpu")


@pytest.fixture(autouse=True)
def _torch_threads_restored():
    """A test (or a job it calls in process) may set torch's thread count; the next test gets it back, so a
    leaked setting never slows or changes the rest of the suite."""
    threads = torch.get_num_threads()
    yield
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
