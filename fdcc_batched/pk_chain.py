"""A float64-exact pytorch-kinematics ``SerialChain`` built from a :class:`~fdcc_batched.urdf.ChainSpec`."""

from __future__ import annotations

import torch
import pytorch_kinematics as pk
import pytorch_kinematics.transforms as tf
from pytorch_kinematics import frame as pk_frame

from .urdf import ChainSpec


def build_serial_chain(spec: ChainSpec, dtype: torch.dtype, device: str | torch.device) -> pk.SerialChain:
    """Build the pytorch-kinematics chain base → joints → end effector from ``spec``.

    pytorch-kinematics 0.10's own URDF loader converts every joint origin through a float32 ``rpy``
    tensor and a float32 ``Transform3d``; ``chain.to(torch.float64)`` later only widens the already
    rounded numbers, so FK stays off by 4e-8 … 4.5e-7 m. Here the frames are assembled directly from the
    float64 transforms of the parsed spec (fixed joints folded in), which keeps the chain exact to
    ~1e-15 and gives the same frame sequence the fused Warp path uses.
    """
    device = torch.device(device)

    def joint(name: str | None, T, jtype: str, axis=None, limits=None) -> pk_frame.Joint:
        offset = tf.Transform3d(matrix=torch.as_tensor(T, dtype=dtype, device=device))
        axis_t = None if axis is None else torch.as_tensor(axis, dtype=dtype, device=device)
        return pk_frame.Joint(name, offset=offset, joint_type=jtype, axis=axis_t, dtype=dtype, device=device,
                              limits=limits)

    root = pk_frame.Frame(spec.base_link, link=pk_frame.Link(spec.base_link),
                          joint=pk_frame.Joint(dtype=dtype, device=device))
    parent = root
    for i in range(spec.dof):
        child = pk_frame.Frame(
            spec.link_names[i],
            link=pk_frame.Link(spec.link_names[i]),
            joint=joint(spec.joint_names[i], spec.origins[i], "revolute", spec.axes[i],
                        (float(spec.lower[i]), float(spec.upper[i]))),
        )
        parent.children = [child]
        parent = child
    if spec.ee_link != spec.link_names[-1]:
        parent.children = [pk_frame.Frame(spec.ee_link, link=pk_frame.Link(spec.ee_link),
                                          joint=joint(f"{spec.ee_link}_fixed", spec.T_n_E, "fixed"))]
    chain = pk.SerialChain(pk.Chain(root, dtype=dtype, device=device), spec.ee_link, dtype=dtype, device=device)
    return chain.to(dtype=dtype, device=device)
