"""Exposure and tone mapping: from luminance [cd/m²] to display values, with white stated.

Notes
-----
A preview is scene-referred luminance L (linear RGB, cd/m² per channel, Rec. 709
primaries) divided by the *white* luminance L_w [cd/m²]: the luminance shown as display
white. Two previews with the same L_w compare honestly: the same luminance gives the same
pixel. With x = L/L_w:

- ``linear``: display = min(x, 1) per channel (L_w and above are white, the rest linear);
- ``reinhard``: the luminance Y = LUMA·x is compressed to Y_d = 2Y/(1 + Y) — Reinhard's
  Y/(1 + Y) scaled so that Y = 1 (L_w) is white and shadows keep twice the linear
  brightness — and the RGB scaled by Y_d/Y (hue kept), then clipped to 1.

Then the sRGB transfer function (IEC 61966-2-1) encodes the result to 8 bits.
``auto_white`` picks L_w as a high percentile of the lit pixels' luminance, for a first look;
the value chosen is reported so a second preview can reuse it.

References
----------
E. Reinhard, M. Stark, P. Shirley, J. Ferwerda, "Photographic tone reproduction for digital
images", SIGGRAPH 2002. IEC 61966-2-1:1999 (sRGB). ITU-R BT.2035 (100 cd/m² reference
white of SDR displays, this module's default L_w).
"""

from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])
TONES = ("linear", "reinhard")
#: the default white luminance [cd/m²]: the SDR display reference white (ITU-R BT.2035)
DEFAULT_WHITE = 100.0
#: percentile of the lit pixels' luminance used as white by :func:`auto_white`
AUTO_PERCENTILE = 99.0


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """sRGB transfer function of linear values in [0, 1]."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def tone_map(lum_rgb: np.ndarray, white: float, tone: str = "linear") -> np.ndarray:
    """Display values in [0, 1] (linear light, before sRGB) of luminance ``lum_rgb``
    (…, 3) [cd/m²] with ``white`` [cd/m²] shown as white."""
    if not (np.isfinite(white) and white > 0):
        raise ValueError("white must be a positive luminance")
    x = np.maximum(np.asarray(lum_rgb, float), 0.0) / white
    if tone == "linear":
        return np.minimum(x, 1.0)
    if tone == "reinhard":
        y = x @ LUMA
        scale = np.where(y > 0, 2.0 / (1.0 + y), 0.0)
        return np.minimum(x * scale[..., None], 1.0)
    raise ValueError(f"unknown tone mapping '{tone}' ({', '.join(TONES)})")


def to_8bit(lum_rgb: np.ndarray, white: float, tone: str = "linear") -> np.ndarray:
    """uint8 sRGB image (…, 3) of luminance ``lum_rgb`` [cd/m²]."""
    return np.round(255.0 * srgb_encode(tone_map(lum_rgb, white, tone))).astype(np.uint8)


def auto_white(lum_rgb: np.ndarray, percentile: float = AUTO_PERCENTILE) -> float:
    """A white luminance [cd/m²]: the ``percentile`` of the luminance of the pixels that
    receive any light (DEFAULT_WHITE if none do)."""
    y = (np.asarray(lum_rgb, float) @ LUMA).ravel()
    y = y[y > 0]
    if len(y) == 0:
        return DEFAULT_WHITE
    w = float(np.percentile(y, percentile))
    return w if w > 0 else DEFAULT_WHITE
