"""Colour: the projection of RGB that best separates an obstacle from its floor (Fisher).

The GMF works on one channel. A camera's luma (ITU-R 601, what a gray frame is) can hide a
coloured obstacle: an orange puck on a beige floor differs from it by a tenth of the range
in luma and by a third in blue. So a template photographed in colour carries a projection
of RGB: Fisher's linear discriminant between its floor and its obstacle,

    w ∝ (Σ_f + λ I)⁻¹ (μ_o - μ_f),

with ``μ_f``, ``Σ_f`` the mean and covariance of the floor's colours (the photo's border)
and ``μ_o`` the obstacle's mean colour (the pixels far from the floor in Mahalanobis
distance, around the middle). It maximises the contrast-to-noise ratio
``(w · Δμ)² / wᵀ Σ_f w`` over every projection, luma included. A frame is then seen through
``gray = luma(μ_f) + w · (rgb - μ_f)``, scaled so that the obstacle's contrast there is the
colour distance ``|Δμ|`` (its sign luma's, dark when luma cannot tell), and the template is
made from its photo seen the same way. Where the projection separates no better than luma
(:data:`MIN_GAIN` of its ratio), luma is kept: a gray template stays a gray one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TemplateError

#: ITU-R 601 luma weights (what OpenCV's RGB-to-gray conversion uses).
LUMA = np.array([0.299, 0.587, 0.114])
#: A projection is used only when its contrast-to-noise ratio is this many times luma's.
MIN_GAIN = 1.5
#: The floor's covariance is regularised by this fraction of its trace (a floor of one
#: colour would otherwise make it singular).
RIDGE = 0.05


@dataclass(frozen=True)
class Projection:
    """``gray = offset + weights · rgb``: a frame's RGB seen as one channel.

    Attributes
    ----------
    weights : tuple of float
        The projection of R, G and B.
    offset : float
        Added, so the floor keeps its luma level.
    gain : float
        Its contrast-to-noise ratio over luma's, on the photo it was made from.
    """

    weights: tuple
    offset: float
    gain: float

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """The frame ``rgb`` ``(h, w, 3)`` through the projection, float32 ``(h, w)``."""
        f = np.asarray(rgb, np.float32)
        w = np.asarray(self.weights, np.float32)
        return np.ascontiguousarray(f @ w + np.float32(self.offset))

    def summary(self) -> str:
        """A few words: the weights and the gain over luma."""
        r, g, b = self.weights
        return f"colour {r:+.2f} R {g:+.2f} G {b:+.2f} B ({self.gain:.1f}x luma's contrast/noise)"


def separating_projection(rgb: np.ndarray) -> Projection | None:
    """Fisher's projection of an RGB photo of one obstacle on its floor (see the module
    docstring), or None where it separates no better than luma.

    Raises
    ------
    TemplateError
        The photo is too small to hold a floor around the obstacle.

    Examples
    --------
    >>> rgb = np.ones((40, 40, 3)) * [0.8, 0.72, 0.56]
    >>> rgb += np.random.default_rng(0).normal(0, 0.02, rgb.shape)
    >>> rgb[12:28, 12:28] = [0.95, 0.55, 0.2]  # orange on beige
    >>> p = separating_projection(rgb)
    >>> p.gain > 2, round(float(p.apply(rgb)[20, 20] - p.apply(rgb)[2, 2]), 1)
    (True, -0.4)
    """
    f = np.asarray(rgb, np.float64)[..., :3]
    h, w = f.shape[:2]
    if h < 8 or w < 8:
        raise TemplateError(f"template is too small ({w} x {h} px) to tell its colours apart")
    border = np.concatenate([f[:2].reshape(-1, 3), f[-2:].reshape(-1, 3)])
    border = np.concatenate([border, f[:, :2].reshape(-1, 3), f[:, -2:].reshape(-1, 3)])
    mu_f = np.median(border, axis=0)
    cov = np.cov((border - mu_f).T) + RIDGE * np.eye(3) * max(np.trace(np.cov(border.T)) / 3, 1e-8)
    inv = np.linalg.inv(cov)
    d = f - mu_f
    m2 = np.einsum("...i,ij,...j->...", d, inv, d)
    mid = np.zeros((h, w), bool)
    mid[h // 4 : h - h // 4, w // 4 : w - w // 4] = True
    far = (m2 > 16.0) & mid  # 4 robust-ish spreads from the floor, in the middle
    if far.sum() < 9:
        return None
    delta = np.median(f[far], axis=0) - mu_f
    weights = inv @ delta
    snr = float(delta @ weights)  # (w·Δ)² / wᵀΣw for w = Σ⁻¹Δ
    luma = float((LUMA @ delta) ** 2 / (LUMA @ cov @ LUMA))
    if snr < MIN_GAIN**2 * max(luma, 1e-12):
        return None
    sign = np.sign(LUMA @ delta) or -1.0
    weights *= sign * np.linalg.norm(delta) / (weights @ delta)
    offset = float(LUMA @ mu_f - weights @ mu_f)
    return Projection(
        tuple(float(v) for v in weights), offset, float(np.sqrt(snr / max(luma, 1e-12)))
    )


def frame_projection(rgb: np.ndarray, dark: bool) -> Projection | None:
    """For a gray template and a colour frame: the projection that best separates the
    frame's floor from what stands out of it (the obstacles, when they are what most of it
    is), or None where it does no better than luma (:data:`MIN_GAIN`).

    The floor is the frame's median colour, its spread the covariance of the pixels nearest
    it (the closer half in Mahalanobis distance, rescaled); what stands out is the pixels
    beyond 4 such spreads on the obstacles' side of the floor in luma (darker, for ``dark``
    obstacles), its colour their median. Computed on every fourth pixel.

    Examples
    --------
    >>> rgb = np.ones((60, 80, 3)) * [0.8, 0.72, 0.56]
    >>> rgb += np.random.default_rng(1).normal(0, 0.02, rgb.shape)
    >>> rgb[10:30, 10:30] = rgb[35:55, 40:60] = [0.95, 0.55, 0.2]
    >>> p = frame_projection(rgb, dark=True)
    >>> p.gain > 1.5, p.weights[2] > 0.5  # blue tells orange from beige
    (True, True)
    """
    f = np.asarray(rgb, np.float64)[::4, ::4, :3].reshape(-1, 3)
    mu_f = np.median(f, axis=0)
    d = f - mu_f
    cov = np.cov(d.T) + RIDGE * np.eye(3) * max(np.trace(np.cov(d.T)) / 3, 1e-8)
    m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)
    near = m2 <= np.median(m2)  # the floor's core: its covariance, rescaled to the whole
    cov = np.cov(d[near].T) * 2.5 + RIDGE * np.eye(3) * max(np.trace(np.cov(d[near].T)) / 3, 1e-8)
    inv = np.linalg.inv(cov)
    m2 = np.einsum("ij,jk,ik->i", d, inv, d)
    side = (d @ LUMA < 0) if dark else (d @ LUMA > 0)
    far = (m2 > 16.0) & side
    if far.sum() < 20:
        return None
    delta = np.median(f[far], axis=0) - mu_f
    weights = inv @ delta
    snr = float(delta @ weights)
    luma = float((LUMA @ delta) ** 2 / (LUMA @ cov @ LUMA))
    if snr < MIN_GAIN**2 * max(luma, 1e-12):
        return None
    sign = -1.0 if dark else 1.0
    weights *= sign * np.linalg.norm(delta) / (weights @ delta)
    offset = float(LUMA @ mu_f - weights @ mu_f)
    return Projection(
        tuple(float(v) for v in weights), offset, float(np.sqrt(snr / max(luma, 1e-12)))
    )
