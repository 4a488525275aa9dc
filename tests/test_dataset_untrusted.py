"""Datasets as untrusted files: a file cut anywhere or with corrupted bytes either loads and validates or
raises DatasetError naming the file; never a raw h5py/numpy error, never silently wrong data."""

import numpy as np
import pytest

from warp_assembly.demos.dataset import DatasetError, Demo, load_demos, make_env_args, write_demos

ENV = make_env_args("toy_brick", {"dt": 0.01})


def _demo(T, seed):
    rng = np.random.default_rng(seed)
    x = np.zeros((T, 7), np.float32)
    x[:, 0] = np.linspace(0.03, 0.0, T)
    x[:, 3] = 1.0
    f = rng.uniform(-5, 5, (T, 6)).astype(np.float32)
    f[-1] = 0
    return Demo(x=x, x_dot=np.zeros((T, 6), np.float32), f_h=f, t=np.arange(T) * 0.01,
                meta={"task": "toy_brick", "start_pose": x[0], "seed": seed, "success": True})


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    p = tmp_path_factory.mktemp("ds") / "d.hdf5"
    write_demos(p, [_demo(300, i) for i in range(4)], ENV)
    return p.read_bytes()



def test_the_well_formed_file_loads_with_its_values(tmp_path, raw):
    """Positive control for the tests below: the very bytes they cut or corrupt load, as a copy under another
    name, and give back what was written (a loader that rejected every file would pass those tests alone)."""
    p = tmp_path / "whole.hdf5"
    p.write_bytes(raw)
    ds = load_demos(p)
    want = [_demo(300, i) for i in range(4)]
    assert len(ds) == 4 and ds.keys == [f"demo_{i}" for i in range(4)]
    assert ds.env_args["env_name"] == "toy_brick"
    for d, w in zip(ds.demos, want):
        for name in ("x", "x_dot", "f_h", "t"):
            np.testing.assert_array_equal(getattr(d, name), getattr(w, name), err_msg=name)
        assert d.f_h.dtype == np.float32 and d.t.dtype == np.float64
        assert d.meta["seed"] == w.meta["seed"] and d.meta["task"] == "toy_brick" and d.meta["success"] is True
        np.testing.assert_array_equal(d.meta["start_pose"], w.meta["start_pose"])
    # the demos differ from one another, so a loader returning one demo four times fails too
    assert not np.array_equal(ds.demos[0].f_h, ds.demos[1].f_h)

@pytest.mark.parametrize("cut", [0.0, 0.001, 0.01, 0.1, 0.3, 0.6, 0.9, 0.99, 0.9999])
def test_truncated_anywhere(tmp_path, raw, cut):
    p = tmp_path / "cut.hdf5"
    p.write_bytes(raw[: int(cut * len(raw))])
    with pytest.raises(DatasetError, match="cut.hdf5"):
        load_demos(p)


@pytest.mark.parametrize("seed", range(12))
def test_corrupted_bytes_load_valid_or_raise_dataset_error(tmp_path, raw, seed):
    rng = np.random.default_rng(seed)
    data = bytearray(raw)
    start = int(rng.integers(0, len(data) - 64))
    data[start:start + 64] = rng.bytes(64)
    p = tmp_path / "bad.hdf5"
    p.write_bytes(bytes(data))
    try:
        ds = load_demos(p)
    except DatasetError:
        return
    # it loaded: then everything the loader promises still holds
    for d in ds.demos:
        assert np.isfinite(d.x).all() and np.isfinite(d.f_h).all()
        np.testing.assert_allclose(np.linalg.norm(d.x[:, 3:], axis=1), 1.0, atol=1e-3)
