"""Fitting views to one size the way upstream's loader does (torchvision ``Resize`` semantics).

``crop`` is upstream's ``BaseDataConfig.pixel_transforms_resize``: ``Resize(min(size))`` (short
side to the target, bilinear, antialiased) then ``CenterCrop(size)``. ``stretch`` resizes to
``size`` directly, as the canvas, upstream's converter and its inference server fit tactile
views. uint8 views come back uint8 (rounded, like torchvision); float views stay float.
"""

from __future__ import annotations

import torch
from torch.nn import functional

from tacdata.canvas import Fit

__all__ = ["fit_view"]


def fit_view(
    view: torch.Tensor, size: tuple[int, int], fit: Fit | str, *, grey: bool = False
) -> torch.Tensor:
    """Frames ``(..., C, H, W)`` to ``(..., C, size[0], size[1])`` by ``fit``; a no-op at that size.

    ``grey``: the view is one grey channel, or three equal ones (stress maps): one channel is
    resized and shown as three (a zero-copy ``expand``).
    """
    if grey:
        one = fit_view(view[..., :1, :, :], size, fit)
        return one.expand(*one.shape[:-3], 3, *one.shape[-2:])
    th, tw = int(size[0]), int(size[1])
    h, w = int(view.shape[-2]), int(view.shape[-1])
    if (h, w) == (th, tw):
        return view
    fit = Fit(fit)
    if fit is Fit.STRETCH:
        rh, rw = th, tw
    else:  # torchvision Resize(int): the short side to min(size), the long side truncated
        short = min(th, tw)
        rh, rw = (short, int(short * w / h)) if h <= w else (int(short * h / w), short)
    out = _resize(view, rh, rw)
    if (rh, rw) != (th, tw):  # torchvision CenterCrop
        top, left = round((rh - th) / 2.0), round((rw - tw) / 2.0)
        out = out[..., top : top + th, left : left + tw]
    return out


def _resize(view: torch.Tensor, h: int, w: int) -> torch.Tensor:
    lead = view.shape[:-3]
    flat = view.reshape(-1, *view.shape[-3:])
    # antialiasing only acts when shrinking; upsampling takes the plain (much faster) kernel
    shrink = h < flat.shape[-2] or w < flat.shape[-1]
    out = functional.interpolate(
        flat.float(), size=(h, w), mode="bilinear", align_corners=False, antialias=shrink
    )
    if view.dtype == torch.uint8:
        out = out.round_().clamp_(0, 255).to(torch.uint8)
    return out.reshape(*lead, *out.shape[-3:])
