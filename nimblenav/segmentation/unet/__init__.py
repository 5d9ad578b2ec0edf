"""The paper's U-Net for road segmentation (its §III-B), ROS-free.

- :mod:`.model`: the network (configurable base width and depth; 64/4 is the paper's 31 M model).
- :mod:`.losses`: BCE + alpha * Dice (paper's alpha 0.0005, minimising form) and Dice loss.
- :mod:`.metrics`: road IoU, Dice/F1, pixel accuracy, two-class mIoU, Mnih's relaxed breakeven.
- :mod:`.data`: Massachusetts Roads from a local copy, synthetic road scenes, joint augmentation.
- :mod:`.checkpoint`: self-describing atomic checkpoints, ``load_model`` with clear errors.
- :mod:`.fast`: the fast CPU path (BN folding, channels_last, bf16 with fp32 fallback, TorchScript).
- :mod:`.engines`: torch / ONNX Runtime engines and the per-machine choice of the fastest (cached).
- :mod:`.infer`: tiled, blended inference on any image size; ``free_space(image, checkpoint)``.
- :mod:`.train`: the training / evaluation CLI (``scripts/train_unet``).

Submodules are imported explicitly (``from nimblenav.segmentation.unet.infer import free_space``)
so that importing the package does not pull in torch.

:data:`SHIPPED_CHECKPOINT` is the checkpoint that ships inside the package (package data, so the
devel space, ``catkin install`` and pip installs all have it): a base-8, depth-4 U-Net trained on
generated road scenes only, never on a real aerial photograph (docs/unet.md). Used wherever
``--method unet`` is given no checkpoint.
"""
from __future__ import annotations

import os

SHIPPED_CHECKPOINT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "weights", "roads_b8d4.pt")
