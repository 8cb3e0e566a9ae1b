"""A written figure is a real figure, not merely a non-empty file: for the study and plot tests."""

from pathlib import Path

import numpy as np


def assert_png(path, min_pixels=(200, 300)):
    """``path`` decodes as an image at least ``min_pixels`` (height, width) with something drawn on it."""
    import cv2
    image = cv2.imread(str(path))
    assert image is not None, f"{path}: not a readable image"
    assert image.shape[0] >= min_pixels[0] and image.shape[1] >= min_pixels[1], f"{path}: {image.shape}"
    assert distinct_colours(image) >= 3, f"{path}: a blank canvas"


def distinct_colours(image):
    """How many colours an 8-bit image holds: each pixel's channels packed into one integer (``np.unique`` of
    pixel rows with ``axis=0`` takes seconds on a figure; this takes milliseconds)."""
    pixels = image.reshape(-1, image.shape[-1] if image.ndim == 3 else 1).astype(np.uint64)
    codes = np.zeros(len(pixels), dtype=np.uint64)
    for channel in pixels.T:
        codes = (codes << np.uint64(8)) | channel
    return np.unique(codes).size


def assert_pdf(path):
    """``path`` is a complete PDF document with at least one page."""
    data = Path(path).read_bytes()
    assert data.startswith(b"%PDF-"), f"{path}: no PDF header"
    assert b"%%EOF" in data[-1024:], f"{path}: no end-of-file marker (truncated?)"
    assert b"/Type /Page" in data or b"/Type/Page" in data, f"{path}: no page"


def assert_figure(path):
    """A ``.png`` or ``.pdf`` figure (see :func:`assert_png`, :func:`assert_pdf`)."""
    suffix = Path(path).suffix
    assert suffix in (".png", ".pdf"), f"{path}: not a figure"
    (assert_png if suffix == ".png" else assert_pdf)(path)
